"""The compiled backend: numba kernels fused into one right-hand side, integrated by CVODE."""

__all__: list[str] = []  # its modules are imported by name
