"""Reads every TensorBoard run under a log directory with TensorBoard's own event multiplexer (the
one its server uses, restart purging included) and prints, as JSON, per run: the scalar plugin's
tags with their (step, value) points and the text plugin's tags with their (step, text) points."""

import json
import sys

from tensorboard.backend.event_processing import plugin_event_multiplexer
from tensorboard.util import tensor_util

mux = plugin_event_multiplexer.EventMultiplexer(
    tensor_size_guidance={"scalars": 0, "text": 0}  # 0: keep every point, no sampling
)
mux.AddRunsFromDirectory(sys.argv[1])
mux.Reload()
out = {}
for plugin, key in [("scalars", "scalars"), ("text", "texts")]:
    for run, tags in mux.PluginRunToTagToContent(plugin).items():
        r = out.setdefault(run, {"scalars": {}, "texts": {}})
        for tag in tags:
            points = []
            for e in mux.Tensors(run, tag):
                v = tensor_util.make_ndarray(e.tensor_proto).item()
                points.append([e.step, v.decode() if isinstance(v, bytes) else v])
            r[key][tag] = points
json.dump(out, sys.stdout)
