"""Checks an export directory's ONNX graphs in the reference tools: onnx.checker (full check)
and onnxruntime, against outputs computed by burn.

usage: check_onnx.py EXPORT_DIR CASES_DIR TOLERANCE

CASES_DIR holds, per graph `G.onnx`, one `G.<input>.npy` per graph input and `G.expected.npy`.
An input whose graph shape has a fixed first axis of 1 but whose case has K rows is fed row by
row; the expected output then has a leading axis of K. Prints the max abs error per graph and
exits 1 when one is above TOLERANCE.
"""
import pathlib
import sys

import numpy as np
import onnx
import onnxruntime as ort


def main():
    export, cases, tolerance = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), float(sys.argv[3])
    worst = 0.0
    graphs = sorted(export.glob("*.onnx"))
    if not graphs:
        sys.exit(f"{export}: no .onnx files")
    for path in graphs:
        model = onnx.load(str(path))
        onnx.checker.check_model(model, full_check=True)
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        name = path.stem
        feeds = {i.name: np.load(cases / f"{name}.{i.name}.npy") for i in session.get_inputs()}
        expected = np.load(cases / f"{name}.expected.npy")
        batched = [i.name for i in session.get_inputs() if i.shape[0] == 1 and feeds[i.name].shape[0] > 1]
        if batched:
            rows = feeds[batched[0]].shape[0]
            outputs = []
            for k in range(rows):
                feed = {n: (v[k : k + 1] if n in batched else v) for n, v in feeds.items()}
                outputs.append(session.run(None, feed)[0])
            got = np.stack(outputs)
        else:
            got = session.run(None, feeds)[0]
        if got.shape != expected.shape:
            sys.exit(f"{path}: output shape {got.shape}, expected {expected.shape}")
        error = float(np.max(np.abs(got - expected)))
        worst = max(worst, error)
        print(f"{path.name}: checker ok, onnxruntime max abs error {error:.3g} over {expected.size} values")
    if worst > tolerance:
        sys.exit(f"max abs error {worst:.3g} above {tolerance}")


if __name__ == "__main__":
    main()
