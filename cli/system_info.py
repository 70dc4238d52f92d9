"""What nomo runs on: BLAS, DOLFINx, PETSc, SLEPc, MPI (for `nomo info --system` and the demo header)."""
from __future__ import annotations

import os
import platform


def loaded_blas() -> str:
    """The BLAS library mapped into this process (after PETSc and numpy are loaded).

    Debian's alternatives decide which libblas.so.3 is used: the reference
    (netlib) BLAS makes MUMPS factorisations about 4.5x slower than OpenBLAS.
    """
    libs = set()
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                path = line.split()[-1] if len(line.split()) >= 6 else ""
                name = os.path.basename(path).lower()
                if name.startswith("libblas") or name.startswith("libopenblas") or "blis" in name:
                    libs.add(os.path.realpath(path))
    except OSError:
        return "unknown (no /proc/self/maps)"
    if not libs:
        return "none loaded"
    kinds = []
    for lib in sorted(libs):
        if "openblas" in lib:
            kinds.append(f"OpenBLAS ({lib})")
        elif "blis" in lib or "mkl" in lib:
            kinds.append(lib)
        elif "/blas/" in lib or "libblas.so" in lib:
            kinds.append(f"reference BLAS ({lib}) - slow: install libopenblas0-pthread")
        else:
            kinds.append(lib)
    return "; ".join(kinds)


def system_info() -> dict[str, str]:
    """Python, platform, Debian, DOLFINx/PETSc/SLEPc, gmsh, MPI, ranks, MUMPS and BLAS in use."""
    import gmsh
    import numpy  # noqa: F401 - loads numpy's BLAS too
    from mpi4py import MPI
    from petsc4py import PETSc

    from reference.dolfinx_compat import versions

    info = {"python": platform.python_version(), "platform": platform.platform()}
    try:
        with open("/etc/os-release") as fh:
            os_rel = dict(line.strip().split("=", 1) for line in fh if "=" in line)
        info["debian"] = os_rel.get("PRETTY_NAME", "?").strip('"')
    except OSError:
        pass
    info.update(versions())
    info["gmsh"] = gmsh.__version__
    info["mpi"] = MPI.Get_library_version().splitlines()[0].strip()
    info["ranks"] = str(MPI.COMM_WORLD.size)
    info["mumps"] = "yes" if _has_mumps(PETSc) else "NO (direct solves unavailable)"
    info["blas"] = loaded_blas()
    return info


def _has_mumps(PETSc) -> bool:
    return bool(PETSc.Sys.hasExternalPackage("mumps"))


def format_info(info: dict[str, str]) -> str:
    """``info`` as aligned `key  value` lines."""
    width = max(len(k) for k in info)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in info.items())
