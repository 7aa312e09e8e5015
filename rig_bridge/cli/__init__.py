"""The rig commands of ``vfs`` (entry points ``vfs.commands``): ``rig-sim`` and ``replay``
(:mod:`.rig`), ``hybrid`` (:mod:`.hybrid`), ``view`` (:mod:`.view`). Each module has
``register(subparsers)``."""
