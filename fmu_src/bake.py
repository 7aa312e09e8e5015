"""Bake a bearing into a native FMU's start values: no compiler, no Python in the FMU.

``python build.py --bearing calibrated.json --out MyBearing.fmu [--fmi 3]`` takes a bearing file
(.json/.toml), a calibration result (``vfs calibrate``'s calibrated.json) or a preset name,
turns it into the FMU's parameters (R, r0, n_rings, ring[i].outer_radius/mu_max/mu_ratio/alpha,
activation_displacement) and writes a copy of the native FMU (dist/native/fmiN/VFSBearing.fmu,
built first when missing) whose modelDescription start values are those parameters and whose
``resources/vfs_parameters.txt`` holds the same values for the binary, which reads it at
instantiation (it also carries the baked FMU's own GUID / instantiation token).

It also writes ``resources/vfs_kernel_params.txt``: the bearing's packed kernel parameters
(:mod:`fmu_src.packed`: the ``vfs_params`` of :func:`bearing_model.fast.compile_params`, with a
format version and a CRC-32), which the binary runs while the shape parameters keep their start
values. The bearing is validated here, in Python, once (:class:`bearing_model.BearingSpec`, the
law objects); the binary only checks the kernel's invariants. A law of another kernel kind
than the Mokha form of the FMU parameters (ptv; an exponential whose slow friction exceeds its
fast one) is baked through the packed parameters only: its ring[i].mu_max/mu_ratio/alpha keep
the template's start values and cannot be changed (an error in the FMU).

What the native FMU cannot represent is refused with :class:`BakeError` naming it: more rings
than the FMU has, a friction law without a kernel form (``kernel_form()``), a flat surface,
``k_init`` instead of ``activation_displacement``, non-default iteration settings. For a
bearing of Mokha-form rings the bearing the FMU parameters build is compared with the source
law by law (kernel parameters to 1e-12): never a silently different model.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import uuid
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from bearing_model.errors import VFSError
from fmu_src import packed

PARAM_FILE = "resources/vfs_parameters.txt"


class BakeError(VFSError, ValueError):
    """The bearing cannot be baked into the native FMU (the message names why)."""


def mokha_or_none(law: Any) -> Any:
    """The :class:`bearing_model.friction.Mokha` law of a ring's kernel form, or None when it
    has none (another kernel kind, e.g. ptv, or an exponential outside the Mokha form)."""
    try:
        return mokha_form(law, "")
    except BakeError:
        return None


def mokha_form(law: Any, where: str) -> Any:
    """The native FMU's form of a ring's law: the :class:`bearing_model.friction.Mokha` law of
    the law's own kernel form (``kernel_form()``, the exponential kind: Coulomb, Mokha,
    VelDependent, or any registered law of that kind); :class:`BakeError` naming ``where``
    for a law of another kind or one whose exponential has no Mokha form (a drop below 0 or
    not below the fast friction)."""
    from bearing_model.errors import BearingSpecError
    from bearing_model.fast import kernel_form
    from bearing_model.friction import KERNEL_EXP, Mokha

    form = kernel_form(law)
    name = getattr(law, "law", law)
    if form is None or form[0] != KERNEL_EXP:
        raise BakeError(f"{where}: law '{name}' has no form in the native FMU (the kernel's "
                        "exponential kind only: Coulomb, Mokha, VelDependent)")
    try:
        return Mokha.from_exp(form[1])
    except BearingSpecError as exc:
        raise BakeError(f"{where}: law '{name}' with the kernel form (mu_fast, drop, rate) = "
                        f"{form[1]} has no Mokha form (0 <= drop < mu_fast): {exc}") from None


def fmu_parameters(spec: Any, n_max: int = 5, n_p: int = 7) -> dict[str, float | int]:
    """The FMU parameters for a :class:`bearing_model.BearingSpec` (SI units): per ring the
    Mokha parameters (``ring[i].law = 0``) when the law has a Mokha form, else the law's kernel
    form (``ring[i].law`` its kind, ``ring[i].p[j]`` its parameters; ``n_p`` of them)."""
    from bearing_model.fast import kernel_form

    if not math.isfinite(spec.radius_of_curvature):
        raise BakeError("radius_of_curvature: a flat sliding surface (null) has no FMU "
                        "parameter R")
    if spec.n_rings > n_max:
        raise BakeError(f"rings: {spec.n_rings} rings, the native FMU has at most {n_max}")
    if spec.k_init is not None:
        raise BakeError("k_init: the FMU derives k_init = mu_1 W / d from "
                        "activation_displacement; give activation_displacement instead")
    if (spec.max_iter, spec.tol) != (25, 1e-10):
        raise BakeError(f"iteration: max_iter={spec.max_iter}, tol={spec.tol}: the FMU "
                        "iterates with the defaults 25 / 1e-10")
    p: dict[str, float | int] = {"R": spec.radius_of_curvature, "r0": spec.pad_radius,
                                 "n_rings": spec.n_rings,
                                 "activation_displacement": spec.activation_displacement}
    for i, ring in enumerate(spec.rings, start=1):
        p[f"ring[{i}].outer_radius"] = ring.outer_radius
        mokha = mokha_or_none(ring.friction)
        if mokha is not None:
            p[f"ring[{i}].law"] = 0
            p[f"ring[{i}].mu_max"] = mokha.mu_max
            p[f"ring[{i}].mu_ratio"] = mokha.mu_ratio
            p[f"ring[{i}].alpha"] = mokha.alpha
            continue
        form = kernel_form(ring.friction)
        name = getattr(ring.friction, "law", ring.friction)
        if form is None:
            raise BakeError(f"rings[{i - 1}].friction: law '{name}' has no form in the native "
                            "FMU (no kernel_form())")
        if len(form[1]) > n_p:
            raise BakeError(f"rings[{i - 1}].friction: law '{name}' has {len(form[1])} kernel "
                            f"parameters, the FMU's ring[i].p has {n_p}")
        p[f"ring[{i}].law"] = form[0]
        for j in range(n_p):
            p[f"ring[{i}].p[{j + 1}]"] = form[1][j] if j < len(form[1]) else 0.0
    _check_same(spec, p)
    return p


def tunable(spec: Any) -> bool:
    """Whether the FMU parameters describe ``spec`` exactly (every ring's law has a Mokha form
    or a kernel form of at most 7 parameters): a baked FMU whose shape parameters change then
    rebuilds the bearing from them. True for every bearing :func:`fmu_parameters` accepts."""
    from bearing_model.fast import kernel_form

    forms = [kernel_form(r.friction) for r in spec.rings]
    return all(f is not None and len(f[1]) <= 7 for f in forms)


def _check_same(spec: Any, p: dict[str, float | int]) -> None:
    """The FMU's bearing (built from ``p`` as the native FMU builds it) must have the source's
    geometry and, ring by ring, its kernel form to 1e-12 (and the same k_init rule)."""
    from bearing_model.fast import kernel_form
    from bearing_model.friction import Mokha

    n = int(p["n_rings"])
    if (tuple(p[f"ring[{i}].outer_radius"] for i in range(1, n + 1)), p["r0"], p["R"]) != (
            spec.outer_radii, spec.pad_radius, spec.radius_of_curvature):
        raise BakeError("bearing: the FMU's geometry differs from the source's")
    for i, a in enumerate(spec.rings):
        law = int(p[f"ring[{i + 1}].law"])
        fa = kernel_form(a.friction)
        if law == 0:
            m = Mokha(float(p[f"ring[{i + 1}].mu_max"]), float(p[f"ring[{i + 1}].mu_ratio"]),
                      float(p[f"ring[{i + 1}].alpha"]))
            fb = kernel_form(m)
            if i == 0 and m.mu_high != a.friction.mu_high:
                raise BakeError("rings[0].friction: k_init (mu_1) would differ")
        else:
            fb = (law, tuple(float(p[f"ring[{i + 1}].p[{j + 1}]"])
                             for j in range(len(fa[1]) if fa else 0)))
        if fa is None or fb is None or fa[0] != fb[0] or any(
                abs(x - y) > 1e-12 * max(1.0, abs(x)) for x, y in zip(fa[1], fb[1], strict=True)):
            raise BakeError(f"rings[{i}].friction: the FMU's law {fb} differs from the "
                            f"source's {fa}")


def _number(v: float | int) -> str:
    return str(int(v)) if isinstance(v, int) else repr(float(v))


def bake(spec: Any, template: Path, out: Path, source: str) -> Path:
    """Write ``out``: the native FMU ``template`` with the bearing ``spec`` (read from
    ``source``, named in the FMU's description) baked into its start values."""
    from bearing_model.io import atomic_write, check_paths

    # before anything is read or built: --out is no input (same path or inode, symlinks
    # followed), no directory, device or pipe, and no symlink loop
    check_paths({"--bearing": source, "--template": template}, {"--out": out})
    try:
        with zipfile.ZipFile(template) as z:
            names = z.namelist()
            md = z.read("modelDescription.xml")
            members = {n: z.read(n) for n in names
                       if n not in ("modelDescription.xml", PARAM_FILE, packed.FILE)}
        root = ET.fromstring(md)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, KeyError, ET.ParseError, EOFError) as exc:
        raise BakeError(f"--template {template}: not a native VFS FMU ({type(exc).__name__}: "
                        f"{exc})") from None
    fmi = 3 if root.get("fmiVersion", "").startswith("3") else 2
    n_max = sum(1 for el in root.iter() if el.get("name", "").endswith("].outer_radius"))
    n_p = sum(1 for el in root.iter() if el.get("name", "").startswith("ring[1].p["))
    if not any(el.get("name") == "ring[1].law" for el in root.iter()):
        raise BakeError(f"--template {template}: a native FMU of an older build (no "
                        "ring[i].law parameters): rebuild it with build.py")
    params = fmu_parameters(spec, n_max, n_p)
    key = "guid" if fmi == 2 else "instantiationToken"
    text = "\n".join(f"{k} = {_number(v)}" for k, v in params.items())
    digest = hashlib.sha256((root.get(key, "") + text + packed.body(spec, tunable(spec)))
                            .encode()).digest()
    tok = "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"
    root.set(key, tok)
    from bearing_model.about import generator

    root.set("generationTool", f"{generator()} fmu_src/bake.py (template: "
             f"{root.get('generationTool', '?')})")
    name = spec.meta.get("name") if hasattr(spec, "meta") else None
    root.set("description", f"{root.get('description', '')} Baked bearing: {name or source} "
             "(start values of R, r0, n_rings, ring[i].*, activation_displacement).")
    found = set()
    for el in root.iter():
        n = el.get("name")
        if n in params:
            typed = el if fmi == 3 else next(iter(el))
            typed.set("start", _number(params[n]))
            found.add(n)
    missing = sorted(set(params) - found)
    if missing:
        raise BakeError(f"template FMU {template} has no variable {missing[0]}")
    # the source as one line of printable text (a path may hold a newline or a '#')
    shown = json.dumps(str(source), ensure_ascii=True)
    header = [f"# bearing baked by build.py --bearing from {shown}",
              "# FMU parameter start values (SI units); read by the binary at instantiation",
              f"token = {tok}"]
    body = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    # documentation/index.html of the baked FMU: its own start values, not the template's
    from fmu_src.fmu_docs import DOC, index_html

    if f"{DOC}/index.html" in members:
        members[f"{DOC}/index.html"] = index_html(body, native=True).encode()
    # a temporary file of its own beside --out, renamed onto it when complete, removed on any
    # failure (a full disk) or signal
    try:
        kernel_text = packed.text(spec, tunable(spec), shown)
    except packed.PackError as exc:
        raise BakeError(f"bearing: {exc}") from None
    with atomic_write(out, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", body)
        for n, data in members.items():
            z.writestr(n, data)
        z.writestr(PARAM_FILE, "\n".join([*header, text]) + "\n")
        z.writestr(packed.FILE, kernel_text)
    return out


def read_parameter_file(text: str) -> dict[str, str]:
    """``name -> value text`` of a vfs_parameters.txt (for tests and tools)."""
    out = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = re.fullmatch(r"(\S+)\s*=\s*(.*)", line)
            if m:
                out[m.group(1)] = m.group(2)
    return out
