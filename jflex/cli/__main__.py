from ._main import entry

raise SystemExit(entry())
