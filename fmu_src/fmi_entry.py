"""The native FMU's plain FMI entry points, generated from the standard's own function types.

Most FMI functions of the native bearing FMU either hand their arguments to the core
(fmu_src/native/vfs_fmu*.c, which checks them) or answer fmi2Error/fmi3Error with a reason.
Their signatures are the standard's: this module reads them from the function-type typedefs
of the FMI headers (``fmi2FunctionTypes.h``, ``fmi3FunctionTypes.h``; fmpy's copy) and writes
``vfs_fmi2_entry.c`` / ``vfs_fmi3_entry.c`` at build time from two tables:

- :data:`FORWARD`: the function, and the core call it makes, with ``{1}``, ``{2}``... the
  function's parameters after the instance (``{0}``) in the header's order, ``{name}`` the
  function's name. A function with
  ``nValues`` after ``nValueReferences`` (FMI 3) first checks that the value array is long
  enough;
- :data:`UNSUPPORTED`: the reason each function the FMU does not provide gives (logged with
  the function's name); :data:`NO_SUCH_TYPE`: the FMI 3 accessors of the types the FMU has no
  variable of (an error naming the value references).

The functions with logic of their own (instantiation, the Float64/Boolean accessors with
``time``, doStep of FMI 3, the status queries) are written by hand in fmu_src/native/fmi2.c and
fmi3.c. :func:`entry_source` checks that every function of the standard's interface for
co-simulation is defined exactly once, by the table or by hand.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from bearing_model.errors import VFSError

#: Model-exchange-only functions of FMI 2: a co-simulation FMU does not export them (FMI 2.0.4
#: §2.1.1); FMI 3 asks every FMU to export every function (§2.2.1).
FMI2_MODEL_EXCHANGE = ("fmi2EnterEventMode", "fmi2NewDiscreteStates",
                       "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep",
                       "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
                       "fmi2GetEventIndicators", "fmi2GetContinuousStates",
                       "fmi2GetNominalsOfContinuousStates")

#: FMI 2 accessors -> the core's (Booleans also pass their element size: fmi2Boolean is an int)
_ACCESSORS_2 = {"Real": "real", "Integer": "int", "String": "string"}

FORWARD: dict[int, dict[str, str]] = {
    2: {
        "fmi2SetupExperiment": 'vfs_set_start_time({0}, "{name}", {3})',
        "fmi2EnterInitializationMode": "vfs_enter_init({0})",
        "fmi2ExitInitializationMode": "vfs_exit_init({0})",
        "fmi2Terminate": "vfs_terminate({0})",
        "fmi2Reset": "vfs_reset({0})",
        **{f"fmi2{op}{t}": f"vfs_{op.lower()}_{c}({{0}}, {{1}}, {{2}}, {{3}})"
           for t, c in _ACCESSORS_2.items() for op in ("Get", "Set")},
        "fmi2GetBoolean": "vfs_get_bool({0}, {1}, {2}, {3}, sizeof(fmi2Boolean))",
        "fmi2SetBoolean": "vfs_set_bool({0}, {1}, {2}, {3})",
        "fmi2GetFMUstate": "vfs_get_state({0}, {1})",
        "fmi2SetFMUstate": "vfs_set_state({0}, {1})",
        "fmi2FreeFMUstate": "vfs_free_state({0}, {1})",
        "fmi2SerializedFMUstateSize": "vfs_state_size({0}, {1}, {2})",
        "fmi2SerializeFMUstate": "vfs_serialize({0}, {1}, (unsigned char *){2}, {3})",
        "fmi2DeSerializeFMUstate": "vfs_deserialize({0}, (const unsigned char *){1}, {2}, {3})",
        "fmi2SetRealInputDerivatives": "vfs_set_input_derivatives({0}, {1}, {2}, {3}, {4})",
        "fmi2DoStep": "vfs_do_step({0}, {1}, {2})",
    },
    3: {
        "fmi3EnterInitializationMode": 'vfs_enter_init_at({0}, "{name}", {3})',
        "fmi3ExitInitializationMode": "vfs_exit_init({0})",
        "fmi3Terminate": "vfs_terminate({0})",
        "fmi3Reset": "vfs_reset({0})",
        "fmi3GetInt32": "vfs_get_int({0}, {1}, {2}, (int *){3})",
        "fmi3SetInt32": "vfs_set_int({0}, {1}, {2}, (const int *){3})",
        "fmi3GetBoolean": "vfs_get_bool({0}, {1}, {2}, {3}, sizeof(fmi3Boolean))",
        "fmi3SetBoolean": "vfs_set_bool({0}, {1}, {2}, {3})",
        "fmi3GetString": "vfs_get_string({0}, {1}, {2}, {3})",
        "fmi3SetString": "vfs_set_string({0}, {1}, {2}, {3})",
        "fmi3GetFMUState": "vfs_get_state({0}, {1})",
        "fmi3SetFMUState": "vfs_set_state({0}, {1})",
        "fmi3FreeFMUState": "vfs_free_state({0}, {1})",
        "fmi3SerializedFMUStateSize": "vfs_state_size({0}, {1}, {2})",
        "fmi3SerializeFMUState": "vfs_serialize({0}, {1}, (unsigned char *){2}, {3})",
        "fmi3DeserializeFMUState": "vfs_deserialize({0}, (const unsigned char *){1}, {2}, {3})",
    },
}

_SYNCHRONOUS = "doStep is synchronous"
_NO_ME = "no model exchange"
_NO_CLOCKS = "the FMU has no clocks"
_NO_EVENTS = "event mode is not supported"
_TANGENT = "the outputs k_xx, k_xy, k_yy are the tangent"

UNSUPPORTED: dict[int, dict[str, str]] = {
    2: {
        "fmi2GetDirectionalDerivative":
            f"not provided (providesDirectionalDerivative=false); {_TANGENT}",
        "fmi2GetRealOutputDerivatives": "not supported (maxOutputDerivativeOrder=0)",
        **dict.fromkeys(("fmi2CancelStep", "fmi2GetStatus", "fmi2GetIntegerStatus",
                         "fmi2GetStringStatus"), _SYNCHRONOUS),
    },
    3: {
        "fmi3EnterEventMode": f"{_NO_EVENTS} (hasEventMode=false)",
        "fmi3GetDirectionalDerivative": f"not provided ({_TANGENT})",
        "fmi3GetAdjointDerivative": "not provided",
        **dict.fromkeys(("fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode"),
                        "the FMU has no structural parameters"),
        **dict.fromkeys([f"fmi3{op}{what}{kind}" for op in ("Get", "Set")
                         for what in ("Interval", "Shift") for kind in ("Decimal", "Fraction")],
                        _NO_CLOCKS),
        **dict.fromkeys(("fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates"), _NO_EVENTS),
        **dict.fromkeys(("fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep",
                         "fmi3SetTime", "fmi3SetContinuousStates",
                         "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
                         "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates"),
                        _NO_ME),
        "fmi3EnterStepMode": "only with event mode (the FMU enters Step Mode at the end of "
                             "initialization)",
        "fmi3GetOutputDerivatives": "not provided (maxOutputDerivativeOrder=0)",
        "fmi3ActivateModelPartition": "no scheduled execution",
    },
}

#: FMI 3 accessors of the types without a variable in the FMU
NO_SUCH_TYPE: dict[int, tuple[str, ...]] = {
    2: (),
    3: tuple(f"fmi3{op}{t}" for op in ("Get", "Set")
             for t in ("Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64",
                       "UInt64", "Binary", "Clock")),
}


class EntryPointError(VFSError):
    """The FMI headers and the entry-point tables do not fit together."""


@dataclass(frozen=True)
class Signature:
    """One FMI function type: its return type, and its parameters as declared (each with a
    name: an unnamed header parameter gets ``argN``) and their names."""

    name: str
    returns: str
    params: tuple[str, ...]
    names: tuple[str, ...]


_IDENT = re.compile(r"[A-Za-z_]\w*")


def _param(decl: str, i: int) -> tuple[str, str]:
    words = [w for w in _IDENT.findall(decl) if w != "const"]
    if len(words) >= 2:
        return decl, words[-1]
    name = f"arg{i}"  # a type alone, e.g. fmi2Byte[]: insert a name before the brackets
    k = decl.find("[")
    return (f"{decl[:k]} {name}{decl[k:]}" if k >= 0 else f"{decl} {name}"), name


def signatures(fmi: int, headers: Path) -> dict[str, Signature]:
    """The function types of ``fmi{fmi}FunctionTypes.h`` in ``headers``, by function name."""
    text = (headers / f"fmi{fmi}FunctionTypes.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    found: dict[str, Signature] = {}
    pattern = rf"typedef\s+([\w\s*]+?)\s*\b(fmi{fmi}\w+)TYPE\s*\(([^;]*?)\)\s*;"
    for ret, name, params in re.findall(pattern, text):
        decls = [" ".join(p.split()) for p in params.split(",")]
        if decls == ["void"]:
            decls = []
        pairs = [_param(d, i) for i, d in enumerate(decls)]
        found[name] = Signature(name, " ".join(ret.split()), tuple(p for p, _ in pairs),
                                tuple(n for _, n in pairs))
    if not found:
        raise EntryPointError(f"no fmi{fmi} function types in {headers}")
    return found


def hand_written(source: str) -> list[str]:
    """The FMI functions defined in a glue source (fmi2.c / fmi3.c)."""
    return re.findall(r"^[\w ]+?\**\s*\b(fmi[23]\w+)\s*\([^;{]*\)\s*\{", source, flags=re.M)


def _body(fmi: int, sig: Signature) -> list[str]:
    status = f"fmi{fmi}Status"
    args = ["inst_", *sig.names[1:]]
    if sig.name in FORWARD[fmi]:
        call = FORWARD[fmi][sig.name].format(*args, name=sig.name)
        lines = []
        if "nValues" in sig.names and "nValueReferences" in sig.names:
            lines.append(f'if (nValues < nValueReferences) return ({status})vfs_error(inst_, '
                         f'"{sig.name}", "nValues < nValueReferences");')
        return [*lines, f"return ({status}){call};"]
    if sig.name in NO_SUCH_TYPE[fmi]:
        return [f'return ({status})vfs_no_such_type(inst_, "{sig.name}", valueReferences, '
                f"nValueReferences);"]
    why = UNSUPPORTED[fmi][sig.name].replace("\\", "\\\\").replace('"', '\\"')
    return [f'return ({status})vfs_error(inst_, "{sig.name}", "{why}");']


def entry_source(fmi: int, headers: Path, glue: Path) -> str:
    """The C source of the generated entry points of FMI ``fmi``; ``glue``: the hand-written
    fmi2.c / fmi3.c, checked against the tables (every function of the interface defined once,
    no table entry unknown to the standard)."""
    sigs = signatures(fmi, headers)
    generated = [*FORWARD[fmi], *UNSUPPORTED[fmi], *NO_SUCH_TYPE[fmi]]
    by_hand = hand_written(glue.read_text())
    unknown = sorted(set(generated) - set(sigs))
    if unknown:
        raise EntryPointError(f"fmi{fmi} entry tables name functions the standard does not "
                              f"have: {', '.join(unknown)}")
    twice = sorted({n for n in generated + by_hand if (generated + by_hand).count(n) > 1})
    if twice:
        raise EntryPointError(f"fmi{fmi} functions defined twice: {', '.join(twice)}")
    wanted = set(sigs) - (set(FMI2_MODEL_EXCHANGE) if fmi == 2 else set())
    missing = sorted(wanted - set(generated) - set(by_hand))
    if missing:
        raise EntryPointError(f"fmi{fmi} functions neither generated nor in {glue.name}: "
                              f"{', '.join(missing)}")
    out = [f"/* Generated by fmu_src/fmi_entry.py from fmi{fmi}FunctionTypes.h and its tables: "
           "the plain FMI", f" * {fmi} entry points of the native FMU. Do not edit. */",
           "#include <stddef.h>", "", f'#include "fmi{fmi}Functions.h"', '#include "vfs_fmu.h"',
           ""]
    for name in sorted(generated):
        sig = sigs[name]
        out.append(f"{sig.returns} {name}({', '.join(sig.params)}) {{")
        out.append(f"    vfs_inst *const inst_ = vfs_lookup({sig.names[0]});")
        out += [f"    (void){n};" for n in sig.names[1:]]
        out.append(f"    if (inst_ == NULL) return fmi{fmi}Error;")
        out += [f"    {line}" for line in _body(fmi, sig)]
        out += ["}", ""]
    return "\n".join(out)
