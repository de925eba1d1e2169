"""A small reader of Windows PE (PE32+) DLLs for the tests: machine, exported and imported names.

Written from the PE/COFF specification (DOS stub -> "PE\\0\\0" -> COFF header ->
optional header data directories -> section table for RVA -> file offset).
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

IMAGE_FILE_MACHINE_AMD64 = 0x8664


class PEFile:
    def __init__(self, data: bytes) -> None:
        if data[:2] != b"MZ":
            raise ValueError("not a PE file (no MZ header)")
        (pe,) = struct.unpack_from("<I", data, 0x3C)
        if data[pe:pe + 4] != b"PE\0\0":
            raise ValueError("not a PE file (no PE signature)")
        self.machine, n_sections, self.timestamp, _, _, opt_size, self.characteristics = struct.unpack_from(
            "<HHIIIHH", data, pe + 4)
        opt = pe + 24
        (magic,) = struct.unpack_from("<H", data, opt)
        if magic != 0x20B:
            raise ValueError(f"not a PE32+ (64-bit) image: optional header magic {magic:#x}")
        self.is_dll = bool(self.characteristics & 0x2000)
        dirs = opt + 112
        self.export_rva, self.export_size = struct.unpack_from("<II", data, dirs)
        self.import_rva, self.import_size = struct.unpack_from("<II", data, dirs + 8)
        self.sections = []
        table = opt + opt_size
        for k in range(n_sections):
            name, vsize, vaddr, raw_size, raw_ptr = struct.unpack_from("<8sIIII", data, table + 40 * k)
            self.sections.append((name.rstrip(b"\0").decode(), vaddr, max(vsize, raw_size), raw_ptr))
        self.data = data

    def offset(self, rva: int) -> int:
        for _, vaddr, size, raw in self.sections:
            if vaddr <= rva < vaddr + size:
                return rva - vaddr + raw
        raise ValueError(f"RVA {rva:#x} is in no section")

    def cstring(self, rva: int) -> str:
        off = self.offset(rva)
        return self.data[off:self.data.index(b"\0", off)].decode("ascii")

    def exports(self) -> list[str]:
        if not self.export_rva:
            return []
        off = self.offset(self.export_rva)
        _, _, _, _, _, _, _, n_names, _, names_rva, _ = struct.unpack_from("<IIHHIIIIIII", self.data, off)
        names_off = self.offset(names_rva)
        return [self.cstring(struct.unpack_from("<I", self.data, names_off + 4 * k)[0]) for k in range(n_names)]

    def imported_dlls(self) -> list[str]:
        out = []
        off = self.offset(self.import_rva)
        while True:
            lookup, _, _, name_rva, thunk = struct.unpack_from("<IIIII", self.data, off)
            if not (lookup or name_rva or thunk):
                return out
            out.append(self.cstring(name_rva))
            off += 20


def read_pe(path: Path) -> PEFile:
    return PEFile(Path(path).read_bytes())


def promised_functions(header: Path, model_exchange: bool, co_simulation: bool) -> set[str]:
    """The FMI functions a model description with these interfaces promises, from the standard's header.

    The header lists the common functions first, then one banner per interface
    ("Functions for Model Exchange", "... Co-Simulation", "... Scheduled Execution").
    """
    section, wanted = "common", set()
    for line in Path(header).read_text().splitlines():
        if "Functions for" in line:
            section = "me" if "Model Exchange" in line else "cs" if "Co-Simulation" in line else "other"
        elif "Common Functions" in line:
            section = "common"
        m = re.match(r"\s*FMI[23]_Export\s+\w+TYPE\s+(\w+);", line)
        if m and (section == "common" or (section == "me" and model_exchange) or (section == "cs" and co_simulation)):
            wanted.add(m.group(1))
    return wanted
