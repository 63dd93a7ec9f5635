"""Runs an exported stride policy with onnxruntime and reads it back with the onnx package.

usage: onnx_check.py MODEL OBS_BIN NUM_OBS ACTIONS_BIN
Reads float32 observations (rows of NUM_OBS) from OBS_BIN, writes onnxruntime's float32 actions to
ACTIONS_BIN and prints, as JSON, what the file declares: input/output names and shapes, opset, IR
version, the checker's verdict and the metadata (every value JSON-decoded).
"""

import json
import sys

import numpy as np
import onnx
import onnxruntime as ort

model_path, obs_path, num_obs, actions_path = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]

model = onnx.load(model_path)
onnx.checker.check_model(model, full_check=True)


def shape(v):
    return [d.dim_param if d.HasField("dim_param") else d.dim_value for d in v.type.tensor_type.shape.dim]


obs = np.fromfile(obs_path, dtype="<f4").reshape(-1, num_obs)
session = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
(actions,) = session.run(["actions"], {"obs": obs})
np.ascontiguousarray(actions, dtype="<f4").tofile(actions_path)

print(
    json.dumps(
        {
            "checker": "ok",
            "inputs": [{"name": v.name, "shape": shape(v), "elem_type": v.type.tensor_type.elem_type} for v in model.graph.input],
            "outputs": [{"name": v.name, "shape": shape(v), "elem_type": v.type.tensor_type.elem_type} for v in model.graph.output],
            "opset": max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")),
            "ir_version": model.ir_version,
            "ops": sorted({n.op_type for n in model.graph.node}),
            "rows": int(actions.shape[0]),
            "metadata": {p.key: json.loads(p.value) for p in model.metadata_props},
        }
    )
)
