#!/usr/bin/python3
"""Times the PyTorch reference rollout and predictor at the DINO-WM benchmark scale ("dinowm" preset).

  /usr/bin/python3 bench/torch_rollout_bench.py [--threads 2] [--repeats 5] [--bundle DIR | --write-bundle DIR]

Measurements per drop ratio r in --drop (default 0 and 0.5; S = P - round(r*P) kept patches, a
random_subset(Rng(--subset-seed)) as the engine draws it):
  rollout_s        one rollout of K candidates (default 100), H = 5, F0 = 1 (windows 1,2,3,3,3), one batch
  predictor_b1_s   one predictor call, batch 1, full window (num_hist frames)
  predictor_b16_s  the same with batch 16
Prints one JSON object with median seconds, torch version, threads, the BLAS torch uses and OPENBLAS_CORETYPE /
OPENBLAS_L2_SIZE. Note: Debian's torch links libblas.so.3, which may be the netlib reference BLAS (slow);
--mkldnn moves the Linear layers to oneDNN.
Use --bundle to load weights written by tests/reference/make_reference.py (the C++ benchmark can use the same
bundle); --write-bundle writes a random-weight "dinowm" bundle first (then times it unless --write-only).
"""

import argparse
import json
import os
import platform
import re
import statistics
import sys
import time

import numpy as np
import torch

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(_HERE, "..", "tests", "reference"))
import make_reference as mr  # noqa: E402
import reference_model as rm  # noqa: E402


def _cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("model name", "Model name")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _blas_info():
    """BLAS the torch build uses: its BLAS_INFO and the BLAS/LAPACK libraries mapped into this process."""
    m = re.search(r"BLAS_INFO=([^,]+)", torch.__config__.show())
    libs = set()
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1]
                if re.search(r"blas|lapack|mkl|blis", os.path.basename(path)):
                    libs.add(os.path.realpath(path))
    except OSError:
        pass
    return {"BLAS_INFO": m.group(1) if m else None, "libraries": sorted(libs)}


def use_mkldnn_linears(module):
    """Replaces every nn.Linear under `module` by torch.utils.mkldnn.MkldnnLinear (oneDNN GEMM)."""
    from torch.utils import mkldnn as tum
    for name, child in module.named_children():
        if isinstance(child, torch.nn.Linear):
            setattr(module, name, tum.MkldnnLinear(child, torch.float))
        else:
            use_mkldnn_linears(child)


def _time(fn, warmup, repeats):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (default 2)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per measurement (median reported)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed runs before each predictor measurement")
    ap.add_argument("--rollout-warmup", type=int, default=1, help="untimed runs before each rollout measurement")
    ap.add_argument("--candidates", "-K", type=int, default=100, help="K candidates per rollout (one batch)")
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--drop", type=float, nargs="+", default=[0.0, 0.5], help="drop ratios")
    ap.add_argument("--subset-seed", type=int, default=1, help="Rng seed of the kept-patch subsets")
    ap.add_argument("--seed", type=int, default=0, help="weight seed when no --bundle is given")
    ap.add_argument("--bundle", help="load weights from this bundle folder (model.json + weights)")
    ap.add_argument("--write-bundle", help="write a random-weight dinowm bundle to this folder first")
    ap.add_argument("--write-only", action="store_true", help="with --write-bundle: write and exit")
    ap.add_argument("--mkldnn", action="store_true",
                    help="run the predictor's Linear layers through oneDNN (MkldnnLinear) instead of the BLAS "
                         "torch links (attention matmuls stay on BLAS)")
    ap.add_argument("--skip-rollout", action="store_true", help="time only the predictor calls")
    args = ap.parse_args(argv)

    torch.set_num_threads(args.threads)
    if args.bundle:
        cfg, model = rm.load_bundle(args.bundle)
    else:
        cfg = mr._preset("dinowm")
        model = rm.WorldModel(cfg).eval()
        mr.init_weights(model, args.seed)
        if args.write_bundle:
            mr.write_bundle(model, cfg, args.write_bundle)
            if args.write_only:
                print(json.dumps({"wrote": args.write_bundle}))
                return 0
    if args.mkldnn:
        use_mkldnn_linears(model.predictor)
    d, nh = model.dims, cfg["predictor"]["num_hist"]
    P, E, D, W = d["P"], d["E"], d["D"], d["act_in"]
    g = torch.Generator().manual_seed(123)
    rn = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
    hv, hp, ha = rn(1, P, E), rn(1, cfg["proprio"]["dim"]), torch.zeros(0, W)
    cand = rn(args.candidates, args.horizon, W).clamp(-1, 1)
    gv, gp = rn(P, E), rn(cfg["proprio"]["dim"])

    out = {"bench": "torch_rollout_bench", "torch_version": torch.__version__, "threads": args.threads,
           "torch_num_threads": torch.get_num_threads(), "cpu": _cpu_name(), "cpu_count": os.cpu_count(),
           "blas": _blas_info(), "linears": "mkldnn" if args.mkldnn else "torch default (BLAS)",
           "env": {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OMP_NUM_THREADS")},
           "model": cfg.get("name"), "bundle": args.bundle or args.write_bundle, "P": P, "D": D, "num_hist": nh,
           "K": args.candidates, "H": args.horizon, "F0": 1, "repeats": args.repeats, "results": {}}
    with torch.no_grad():
        for r in args.drop:
            s = P - int(round(r * P))
            idx = list(range(P)) if s == P else rm.random_subset(rm.Rng(args.subset_seed), P, s)
            res = {"S": s, "window_tokens": nh * s}
            for b in (1, 16):
                x = rn(b, nh * s, D)
                res[f"predictor_b{b}_s"], res[f"predictor_b{b}_all"] = _time(
                    lambda: model.predictor(x, idx), args.warmup, args.repeats)
            if not args.skip_rollout:
                res["rollout_s"], res["rollout_all"] = _time(
                    lambda: rm.rollout(model, hv, hp, ha, cand, gv, gp, idx), args.rollout_warmup, args.repeats)
            out["results"][f"drop{r:g}"] = res
            print(f"# drop {r:g}: " + json.dumps({k: v for k, v in res.items() if not k.endswith("_all")}),
                  file=sys.stderr, flush=True)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
