"""Safety of imports: crafted bad FMUs are refused with clear errors, and nothing is left behind."""

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path

import pytest

from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import extract_fmu, load
from balsi.fmi.safety import check_members

from support.fmi_fixtures import fmus  # noqa: F401 - pytest fixture


@pytest.fixture
def work(tmp_path: Path) -> Path:
    folder = tmp_path / "work"
    folder.mkdir()
    return folder


def rewrite(src: Path, dst: Path, *, drop=(), replace=None, add=()) -> Path:
    """Copy an FMU, dropping members by prefix, editing members, adding (name, bytes[, mode])."""
    replace = replace or {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if any(info.filename.startswith(p) for p in drop):
                continue
            data = zin.read(info)
            if info.filename in replace:
                data = replace[info.filename](data)
            zout.writestr(info, data)
        for item in add:
            name, data = item[0], item[1]
            zi = zipfile.ZipInfo(name)
            if len(item) > 2:
                zi.external_attr = item[2] << 16
            zout.writestr(zi, data)
    return dst


def assert_refused(path, message, work, interface="me", exc=FMUError):
    with pytest.raises(exc, match=message) as info:
        load(path, interface, workdir=work, **({"step": 0.1} if interface == "cs" else {}))
    assert str(path) in str(info.value) or Path(path).name in str(info.value)
    assert not os.listdir(work), "the extraction folder was not removed"


@pytest.mark.parametrize(
    "member, message",
    [
        ("../escape.txt", "contains '..'"),
        ("resources/../../escape.txt", "contains '..'"),
        ("/etc/evil", "is an absolute path"),
        ("C:/evil.dll", "is an absolute path"),
        ("binaries\\linux64\\x.so", "contains a backslash"),
    ],
)
def test_paths_escaping_the_extraction_folder_are_refused(fmus, tmp_path, work, member, message):
    bad = rewrite(fmus.path("BouncingBall", "2.0"), tmp_path / "bad.fmu", add=[(member, b"x")])
    assert_refused(bad, message, work)
    assert not (tmp_path / "escape.txt").exists()


def test_symbolic_links_are_refused(fmus, tmp_path, work):
    bad = rewrite(fmus.path("BouncingBall", "3.0"), tmp_path / "link.fmu",
                  add=[("resources/passwd", b"/etc/passwd", stat.S_IFLNK | 0o777)])
    assert_refused(bad, "is a symbolic link", work)


def test_archives_that_are_too_large_are_refused(fmus, work):
    with pytest.raises(FMUError, match="unpacks to more than 1000 bytes"):
        extract_fmu(fmus.path("BouncingBall", "2.0"), "me", workdir=work, max_size=1000)
    assert not os.listdir(work)
    with zipfile.ZipFile(fmus.path("BouncingBall", "2.0")) as zf:
        with pytest.raises(FMUError, match="members"):
            check_members(zf, "x.fmu", max_members=2)


def test_files_that_are_not_fmus_are_refused(tmp_path, work):
    assert_refused(tmp_path / "missing.fmu", "does not exist", work)
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    assert_refused(text, "not a zip archive", work)
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("readme.txt", "hello")
    assert_refused(empty, "no modelDescription.xml", work)
    assert_refused(tmp_path, "is not a file", work)


def test_unsupported_fmi_versions_are_refused(fmus, tmp_path, work):
    src = fmus.path("BouncingBall", "2.0")
    for version, message in (("1.0", "FMI 1.0 is not supported"), ("4.0", "unsupported FMI version '4.0'")):
        bad = rewrite(src, tmp_path / f"v{version}.fmu",
                      replace={"modelDescription.xml": lambda d, v=version: d.replace(b'fmiVersion="2.0"',
                                                                                      f'fmiVersion="{v}"'.encode())})
        assert_refused(bad, message, work)


def test_model_descriptions_that_do_not_validate_are_refused(fmus, tmp_path, work):
    src = fmus.path("BouncingBall", "2.0")
    broken = rewrite(src, tmp_path / "broken.fmu",
                     replace={"modelDescription.xml":
                              lambda d: d.replace(b'causality="output"', b'causality="sideways"', 1)})
    assert_refused(broken, "does not validate", work)
    no_start = rewrite(src, tmp_path / "nostart.fmu",
                       replace={"modelDescription.xml": lambda d: d.replace(b' start="9.81"', b"")})
    assert_refused(no_start, "does not validate.*has no start value", work)
    garbled = rewrite(src, tmp_path / "garbled.fmu", replace={"modelDescription.xml": lambda d: d[: len(d) // 2]})
    assert_refused(garbled, "not well-formed XML", work)


def test_missing_binaries_and_interfaces_are_refused(fmus, tmp_path, work):
    src = fmus.path("TwoLinkArm", "3.0")
    no_bin = rewrite(src, tmp_path / "nobin.fmu", drop=("binaries/",))
    assert_refused(no_bin, r"no binary for this platform: binaries/x86_64-linux/TwoLinkArm.so .*sources", work)
    other = rewrite(src, tmp_path / "other.fmu",
                    replace={}, drop=("binaries/",), add=[("binaries/aarch64-darwin/TwoLinkArm.dylib", b"\0")])
    assert_refused(other, r"binaries present for: \['aarch64-darwin'\]", work)
    assert_refused(fmus.path("BaLSIController", "2.0"), "has no Model Exchange interface", work)


def test_a_binary_that_rejects_the_model_description_is_refused_and_unloaded(fmus, tmp_path, work):
    """A GUID that does not match the binary: instantiation fails, everything is cleaned up."""
    bad = rewrite(fmus.path("LinearSystem", "2.0"), tmp_path / "guid.fmu",
                  replace={"modelDescription.xml": lambda d: d.replace(b'guid="{', b'guid="{0', 1)})
    assert_refused(bad, "instantiate failed.*wrong GUID", work)
    assert_refused(bad, "instantiate failed", work, interface="cs")


def test_interrupts_during_import_clean_up(fmus, work, monkeypatch):
    import fmpy.validation

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fmpy.validation, "validate_fmu", interrupted)
    with pytest.raises(KeyboardInterrupt):
        load(fmus.path("BouncingBall", "2.0"), "me", workdir=work)
    assert not os.listdir(work)


def test_bad_arguments_of_extract_fmu(fmus, tmp_path):
    with pytest.raises(InvalidArgumentError, match="interface must be 'me' or 'cs'"):
        extract_fmu(fmus.path("BouncingBall", "2.0"), "se")
    with pytest.raises(InvalidArgumentError, match="workdir"):
        extract_fmu(fmus.path("BouncingBall", "2.0"), "me", workdir=tmp_path / "nowhere")


def test_cli_check_reports_good_and_bad_fmus(fmus, tmp_path, capsys):
    from balsi.cli import main

    assert main(["fmu", "check", str(fmus.path("TwoLinkArm", "2.0"))]) == 0
    out = capsys.readouterr().out
    assert "FMI 2.0 ME ok" in out and "FMI 2.0 CS ok" in out and "['tau1', 'tau2']" in out
    bad = rewrite(fmus.path("TwoLinkArm", "2.0"), tmp_path / "evil.fmu", add=[("../x", b"")])
    assert main(["fmu", "check", str(bad)]) == 2
    assert "contains '..'" in capsys.readouterr().err


def _with_constructor(src: Path, dst: Path, mark: Path, tmp_path: Path) -> Path:
    """A copy of ``src`` whose linux64 library is one whose constructor writes ``mark``."""
    import shutil
    import subprocess

    code = tmp_path / "ctor.c"
    code.write_text('#include <stdio.h>\n__attribute__((constructor)) static void mark(void) {\n'
                    f'    FILE *f = fopen("{mark}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n}}\n')
    lib = tmp_path / "ctor.so"
    subprocess.run([shutil.which("gcc") or "gcc", "-shared", "-fPIC", "-o", str(lib), str(code)], check=True)
    with zipfile.ZipFile(src) as zf:
        name = next(n for n in zf.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so"))
    return rewrite(src, dst, replace={name: lambda _: lib.read_bytes()})


def test_cli_check_loads_no_native_code_unless_asked(fmus, tmp_path, capsys):
    from balsi.cli import main

    mark = tmp_path / "constructor-ran"
    fmu = _with_constructor(fmus.path("TwoLinkArm", "2.0"), tmp_path / "ctor.fmu", mark, tmp_path)
    assert main(["fmu", "check", str(fmu), "--interface", "me"]) == 0
    out = capsys.readouterr().out
    assert "ok (not loaded)" in out and "outputs ['q1', 'q2', 'qd1', 'qd2'" in out and "4 states" in out
    assert not mark.exists(), "fmu check ran the library's constructor without --load"
    main(["fmu", "check", str(fmu), "--interface", "me", "--load"])  # this library lacks the FMI functions
    capsys.readouterr()
    assert mark.read_text() == "ran"  # the test's library does run when loaded: the check above can fail
