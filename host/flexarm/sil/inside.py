"""Entry point inside the throwaway VM: `python -m flexarm.sil.inside PLAN OUT` on vcan0."""

from __future__ import annotations

import sys
from pathlib import Path

from . import runner, vm


def main(argv: list[str]) -> int:
    plan, out = Path(argv[0]), Path(argv[1])
    try:
        return runner.execute(plan, vm.VM_IFACE, out, in_vm=True, echo=lambda line: print(line, flush=True))
    except Exception as exc:  # the host reads the console: say what broke, then fail
        import traceback

        traceback.print_exc()
        print(f"sil: error inside the VM: {exc}", flush=True)
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
