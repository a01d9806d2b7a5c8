"""Run every benchmark and print ratios against baselines measured in the same run."""

import importlib

for name in ("bench_loop", "bench_camera", "bench_engine"):
    try:
        mod = importlib.import_module(f"benchmarks.{name}")
    except ImportError as exc:
        print(f"{name}: not available ({exc})")
        continue
    mod.main()
    print()
