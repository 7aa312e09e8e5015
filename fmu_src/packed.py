"""The packed kernel parameters of a baked native FMU: ``resources/vfs_kernel_params.txt``.

``build.py --bearing B --out O.fmu`` validates the bearing in Python (the one validator:
:class:`bearing_model.BearingSpec` and the friction-law objects), compiles it with
:func:`bearing_model.fast.compile_params` (the one packing of ``vfs_params``, the one that
:func:`bearing_model.fast.run_history` and ``vfs simulate`` hand to the kernel) and writes that
struct, field by field, into this file. The native FMU reads it at instantiation
(fmu_src/native/vfs_fmu_packed.c) and only checks the kernel's invariants
(``vfs_check_params``); it never converts a law.

Format (ASCII, one ``name = value`` per line, numbers as Python's repr, which reads back to the
same double)::

    # comment lines
    format = vfs-kernel-params
    version = 1
    crc32 = 8 hex digits        (CRC-32, zlib's, of every byte after this line)
    R = ...                     (m; inf for a flat surface)
    ... (the fields of FIELDS)
    ring[i].radius = ...        (outer radius of ring i [m], i = 1..n_rings)
    ring[i].kind = ...          (VFS_LAW_*: 1 exponential, 2 ptv)
    ring[i].p = p0 ... p11      (the law's kernel parameters, VFS_LAW_PARAM_MAX numbers:
                                 bearing_model.friction's kernel_form(), zero-padded)
    law_state0 = s0 ... s15     (the initial friction-law state, VFS_LAW_STATE_MAX numbers)

The pre-sliding stiffness is the bearing file's rule, evaluated by the FMU with its nominal
load W (the input at the end of initialization): ``k_init`` when > 0, else
``k_init_mu * W / k_init_d`` (:meth:`bearing_model.BearingSpec.k_initial`, the same operations).
An unknown format or version, a checksum mismatch, a missing or repeated field or a value that
fails the kernel's invariants makes instantiation fail with an error message (never a crash).
"""

from __future__ import annotations

import zlib
from typing import Any

#: the file in the FMU (beside resources/vfs_parameters.txt)
FILE = "resources/vfs_kernel_params.txt"
FORMAT = "vfs-kernel-params"
VERSION = 1

#: the scalar fields after the header, in file order: (name, C type)
FIELDS = (
    ("R", "double"), ("r0", "double"), ("tol", "double"), ("kc", "double"), ("kt", "double"),
    ("flat", "int"), ("n_rings", "int"), ("vertical", "int"), ("max_iter", "int"),
    ("n_dep", "int"), ("k_init", "double"), ("k_init_mu", "double"), ("k_init_d", "double"),
    ("tunable", "int"),
)


class PackError(ValueError):
    """The bearing has no packed kernel form (no compiled form of a law, too many rings)."""


def _num(v: float) -> str:
    return repr(float(v))


def body(spec: Any, tunable: bool) -> str:
    """The lines after the checksum for a :class:`bearing_model.BearingSpec`; ``tunable``:
    whether the FMU parameters (R, r0, ring[i].mu_max/mu_ratio/alpha, ...) describe the bearing
    exactly (every ring has a Mokha form), so that a change of one rebuilds the bearing from
    them; else such a change is an error."""
    from bearing_model.element import Params
    from bearing_model.fast import LAW_PARAM_MAX, LAW_STATE_MAX, compile_params

    params = Params(spec, 1.0)  # ke: the FMU's own (k_init, or mu_1 W / d at initialization)
    c = compile_params(params)
    if c is None:
        raise PackError("the bearing has no compiled kernel form (a friction law without "
                        "kernel_form(), or more rings than the kernel takes)")
    if spec.k_init is not None:
        k_init, mu1, d = float(spec.k_init), 0.0, 0.0
    else:
        k_init, mu1, d = 0.0, float(spec.rings[0].friction.mu_high), \
            float(spec.activation_displacement)
    values: dict[str, float | int] = {
        "R": c.R, "r0": c.r0, "tol": c.tol, "kc": c.kc, "kt": c.kt, "flat": c.flat,
        "n_rings": c.n_rings, "vertical": c.vertical, "max_iter": c.max_iter, "n_dep": c.n_dep,
        "k_init": k_init, "k_init_mu": mu1, "k_init_d": d, "tunable": int(tunable)}
    lines = [f"{name} = {_num(values[name]) if kind == 'double' else int(values[name])}"
             for name, kind in FIELDS]
    for k in range(c.n_rings):
        law = c.law[k]
        lines += [f"ring[{k + 1}].radius = {_num(c.radii[k])}",
                  f"ring[{k + 1}].kind = {int(law.kind)}",
                  f"ring[{k + 1}].p = " + " ".join(_num(law.p[j]) for j in range(LAW_PARAM_MAX))]
    law0 = list(params.law0) + [0.0] * (LAW_STATE_MAX - len(params.law0))
    lines.append("law_state0 = " + " ".join(_num(x) for x in law0))
    return "\n".join(lines) + "\n"


def text(spec: Any, tunable: bool, source: str = "") -> str:
    """The whole file for ``spec`` (``source``: named in a comment, already one line)."""
    b = body(spec, tunable)
    head = ["# packed kernel parameters (vfs_params) of the baked bearing"
            + (f" {source}" if source else "") + ";",
            "# written by build.py --bearing (fmu_src/packed.py), read by the native FMU at",
            "# instantiation. Do not edit: the checksum covers every byte after its line.",
            f"format = {FORMAT}", f"version = {VERSION}",
            f"crc32 = {zlib.crc32(b.encode()):08x}"]
    return "\n".join(head) + "\n" + b


def read(data: str) -> dict[str, str]:
    """``name -> value text`` of a packed file, the checksum verified (ValueError if not)."""
    marker = "\ncrc32 = "
    i = data.index(marker) + len(marker)
    j = data.index("\n", i) + 1
    if int(data[i:j], 16) != zlib.crc32(data[j:].encode()):
        raise ValueError("checksum mismatch")
    out = {}
    for line in data.splitlines():
        if line and not line.startswith("#"):
            name, _, value = line.partition(" = ")
            out[name] = value
    return out


def ring_p(values: dict[str, str], ring: int) -> tuple[float, ...]:
    """The kernel parameters of ring ``ring`` (1-based) of :func:`read`'s result."""
    return tuple(float(x) for x in values[f"ring[{ring}].p"].split())


__all__ = ["FIELDS", "FILE", "FORMAT", "PackError", "VERSION", "body", "read", "ring_p", "text"]
