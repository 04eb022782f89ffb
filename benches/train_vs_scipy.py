"""The inverse model's Levenberg-Marquardt training: the Rust trainer against
scipy.optimize.least_squares(method='lm') (MINPACK's lmder) on the same data, network and
initial weights, as the time until the test MSE first reaches a common target. Not a test.

    cargo run --release -- package            # WheelDrive.fmu and target/release/diffdrive
    .venv/bin/pip install scipy               # not in tests/python/requirements.txt
    .venv/bin/python benches/train_vs_scipy.py [--data D.csv] [--hidden 8]

The Rust side runs `diffdrive train fit --export-initial P.json`, which writes the scaled
training / validation / test blocks, the seeded initial weights and the trace of its own
fit (time and MSE of each set after each iteration, timed inside the process, so without
process start or data loading). scipy then starts from the same weights with the analytic
Jacobian in numpy (the same backpropagation, vectorised over the samples). The target is the test
MSE the Rust fit stops at (early stopping on the validation block) plus 1 %. Each side's
time is the first moment its test MSE is at or below the target: scipy's test MSE is
judged at every residual evaluation, with that time taken off its clock, and scipy is
stopped there (or after 60 times the Rust time).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
TARGET = TARGET if TARGET.is_absolute() else REPO_ROOT / TARGET
BINARY = TARGET / "release" / "diffdrive"
TARGET_RATIO = 3.0


class Network:
    """The MLP of the export, with the parameter order of the Rust `Mlp::params`: per
    layer the weights row-major (outputs x inputs), then the biases."""

    def __init__(self, sizes, activations):
        self.sizes = sizes
        self.activations = activations
        self.shapes = [(sizes[i + 1], sizes[i]) for i in range(len(sizes) - 1)]

    def unpack(self, p):
        layers, at = [], 0
        for out, inp in self.shapes:
            w = p[at:at + out * inp].reshape(out, inp)
            at += out * inp
            b = p[at:at + out]
            at += out
            layers.append((w, b))
        return layers

    def forward(self, p, x):
        a = x
        acts = [a]
        for (w, b), act in zip(self.unpack(p), self.activations):
            z = a @ w.T + b
            a = np.tanh(z) if act == "tanh" else z
            acts.append(a)
        return acts

    def residuals(self, p, x, y):
        return self.forward(p, x)[-1][:, 0] - y

    def jacobian(self, p, x):
        layers = self.unpack(p)
        acts = self.forward(p, x)
        n = x.shape[0]
        blocks = [None] * len(layers)
        # d y / d z of the last layer.
        last = acts[-1]
        delta = (1.0 - last ** 2) if self.activations[-1] == "tanh" else np.ones_like(last)
        for l in range(len(layers) - 1, -1, -1):
            a_prev = acts[l]
            dw = (delta[:, :, None] * a_prev[:, None, :]).reshape(n, -1)
            blocks[l] = np.hstack([dw, delta])
            if l > 0:
                w = layers[l][0]
                back = delta @ w
                deriv = (1.0 - a_prev ** 2) if self.activations[l - 1] == "tanh" else 1.0
                delta = back * deriv
        return np.hstack(blocks)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, help="dataset CSV (default: generate the default one)")
    parser.add_argument("--hidden", default="8")
    parser.add_argument("--seed", default="1")
    parser.add_argument("--binary", type=Path, default=BINARY)
    args = parser.parse_args()
    try:
        from scipy.optimize import least_squares
    except ImportError:
        sys.exit("scipy is missing: .venv/bin/pip install scipy")
    if not args.binary.is_file():
        sys.exit(f"{args.binary} is missing: cargo run --release -- package")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = args.data
        if data is None:
            data = tmp / "wheel_drive.csv"
            subprocess.run([args.binary, "train", "generate", "--out", data], check=True,
                           stdout=subprocess.DEVNULL)
        export = tmp / "problem.json"
        out = subprocess.run(
            [args.binary, "train", "fit", "--data", data, "--out", tmp / "weights.json",
             "--hidden", args.hidden, "--seed", args.seed, "--export-initial", export,
             "--quiet"],
            check=True, capture_output=True, text=True)
        print(out.stdout.strip())
        problem = json.loads(export.read_text())

    net = Network(problem["sizes"], problem["activations"])
    x = [np.array(b, dtype=float) for b in problem["x"]]
    y = [np.array(b, dtype=float) for b in problem["y"]]
    p0 = np.array(problem["initial_params"], dtype=float)
    scale2 = problem["output_scale"] ** 2

    def mse(p, block):
        r = net.residuals(p, x[block], y[block])
        return float(r @ r) / len(r) * scale2

    rust_final = problem["rust_mse"]["test"]
    target = rust_final * 1.01
    rust_row = next(r for r in problem["rust_trace"] if r["mse"]["test"] <= target)
    rust_time = rust_row["seconds"]

    class Reached(Exception):
        pass

    # scipy's clock: wall time since the start less the time spent judging the test MSE,
    # which is the benchmark's bookkeeping, not the optimiser's work.
    state = {"excluded": 0.0, "evaluations": 0, "reached": None, "best": float("inf")}
    started = time.perf_counter()
    limit = 60.0 * max(rust_time, 0.1)

    def fun(p):
        now = time.perf_counter() - started - state["excluded"]
        judge = time.perf_counter()
        m = mse(p, 2)
        state["evaluations"] += 1
        state["best"] = min(state["best"], m)
        if m <= target:
            state["reached"] = (now, m, state["evaluations"])
        state["excluded"] += time.perf_counter() - judge
        if state["reached"] is not None or now > limit:
            raise Reached()
        return net.residuals(p, x[0], y[0])

    def jac(p):
        return net.jacobian(p, x[0])

    status = "stopped at the target"
    try:
        least_squares(fun, p0, jac=jac, method="lm", max_nfev=100 * len(p0))
        status = "converged"
    except Reached:
        pass
    total = time.perf_counter() - started - state["excluded"]
    reached = state["reached"]

    print(f"network {net.sizes}, {len(p0)} weights; training block {len(y[0])} rows")
    print(f"target test MSE {target:.4e} V^2 (Rust's final {rust_final:.4e} + 1 %)")
    print(f"Rust:  {rust_time:.3f} s to the target (iteration {rust_row['iteration']}); "
          f"{problem['rust_seconds']:.3f} s for the whole fit with early stopping")
    if reached is None:
        print(f"scipy: did not reach the target in {total:.3f} s ({state['evaluations']} "
              f"evaluations, {status}); best test MSE {state['best']:.4e}")
        print(f"ratio scipy / Rust > {total / rust_time:.1f} (target >= {TARGET_RATIO})")
        return
    t, m, i = reached
    ratio = t / rust_time
    print(f"scipy: {t:.3f} s to the target (evaluation {i}, test MSE {m:.4e})")
    print(f"ratio scipy / Rust = {ratio:.1f} (target >= {TARGET_RATIO})")

if __name__ == "__main__":
    main()
