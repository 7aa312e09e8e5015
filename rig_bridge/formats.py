"""The JSON Schemas of the rig bridge's description files: the protocol
(:data:`rig_bridge.schedules.PROTOCOL`) and the rig description (:data:`rig_bridge.rig.RIG_KEYS`),
made by :mod:`bearing_model.io.schemas` from those tables and shipped beside bearing_model's
(``bearing_model/schemas/protocol.schema.json``, ``rig.schema.json``). ``python -m
rig_bridge.formats`` writes them (``--check``: exit 1 when a shipped file is stale)."""

from __future__ import annotations

from collections.abc import Sequence

from bearing_model.io import schemas

from .rig import RIG_FORMAT, RIG_KEYS
from .schedules import PROTOCOL, PROTOCOL_FORMAT


def kinds() -> dict[str, schemas.Kind]:
    """The rig bridge's description files, by kind."""
    return {
        "protocol": (lambda: PROTOCOL, "Rig test protocol", PROTOCOL_FORMAT,
                     "A displacement test protocol for a bearing tester: segments and the"
                     " vertical load, SI units"),
        "rig": (lambda: RIG_KEYS, "Rig description", RIG_FORMAT,
                "A bearing tester: limits, its own effects on the measured force, actuator and"
                " controller, SI units"),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """:func:`bearing_model.io.schemas.main` for the rig bridge's kinds (bearing_model's:
    ``python -m bearing_model.cli.schema``)."""
    return schemas.main(argv, kinds())


if __name__ == "__main__":
    raise SystemExit(main())
