"""The kernel's shared constants: bearing_model/kernel/vfs_laws.h is the generator's output
(bearing_model.kernel.gen_laws, from bearing_model/friction.py and element.py), and the C
sources hold no copy of those numbers by hand."""

from __future__ import annotations

import re

from bearing_model import friction, kernel
from bearing_model.kernel import gen_laws


def test_committed_header_is_the_generators_output():
    assert gen_laws.PATH.read_text() == gen_laws.c_header(), (
        "bearing_model/kernel/vfs_laws.h is stale: run python -m bearing_model.kernel.gen_laws")
    assert gen_laws.main(["--check"]) == 0


def test_header_numbers_read_back_to_the_last_bit():
    text = gen_laws.c_header()
    got = {m[1]: float(m[2].strip("()")) for m in
           re.finditer(r"#define (VFS_\w+) (\(?-?[0-9.e+-]+\)?)", text)}
    assert got["VFS_PTV_LN07"] == friction.PTV_LN07
    assert got["VFS_PTV_PRESSURE_SCALE"] == friction.PTV_PRESSURE_SCALE
    assert got["VFS_HEAT_DIRECT"] == friction.HEAT_DIRECT
    assert got["VFS_LAW_EXP"] == friction.KERNEL_EXP
    assert got["VFS_HEAT_MODES"] == len(friction.HEAT_RATES)
    gains = re.search(r"VFS_HEAT_GAINS \{(.*?)\}", text, re.S)
    assert gains is not None
    assert tuple(float(g.strip(" \\\n")) for g in gains[1].split(",")) == friction.HEAT_GAINS


def test_kernel_sources_hold_no_hand_copy_of_the_law_constants():
    for path in kernel.DIR.glob("*.[ch]"):
        if path.name == "vfs_laws.h":
            continue
        src = path.read_text()
        for number in ("0.35667494393873245", "0.8862269254527579", "460.8271106132982",
                       "0.0058951062059185285", "50e6", "0.79"):
            assert number not in src, f"{path.name} repeats {number} (use vfs_laws.h)"


def test_every_kernel_kind_is_defined_for_c_from_the_one_table():
    """A kernel kind is one entry of friction.KERNEL_KINDS: each KERNEL_<NAME> code is in it,
    the codes are distinct, and the header defines VFS_LAW_<NAME> for each (so a new kernel
    form edits the law's module and its case in vfs_element.c, nothing else by hand)."""
    codes = {n[len("KERNEL_"):]: v for n, v in vars(friction).items()
             if re.fullmatch(r"KERNEL_[A-Z]+", n) and isinstance(v, int)}
    assert codes == {n: c for n, (c, _) in friction.KERNEL_KINDS.items()}
    assert len(set(codes.values())) == len(codes)
    text = gen_laws.c_header()
    for name, code in codes.items():
        assert re.search(rf"#define VFS_LAW_{name} {code}\b", text), name
