from __future__ import annotations

import importlib
import pkgutil
import sys
import time

import flexarm.bench as pkg


def main(argv: list[str]) -> int:
    names = sorted(m.name[len("bench_") :] for m in pkgutil.iter_modules(pkg.__path__) if m.name.startswith("bench_"))
    wanted = argv or names
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        print(f"bench: unknown benchmark(s) {', '.join(unknown)}; have {', '.join(names)}", file=sys.stderr)
        return 2
    status = 0
    for name in wanted:
        print(f"\n== bench {name} ==", flush=True)
        t0 = time.monotonic()
        rc = importlib.import_module(f"flexarm.bench.bench_{name}").main()
        print(f"== bench {name}: {'ok' if not rc else f'FAILED ({rc})'} in {time.monotonic() - t0:.1f} s", flush=True)
        status = status or rc
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
