"""A compact ONNX graph of the AI-IO transformer, written node by node from the network's weights.

torch's exporter writes the network as it is programmed: one convolution per modality, each
wrapped in two Transposes, and every attention head split off and merged back by Reshapes,
Slices and Transposes — about a hundred nodes, whose fixed cost per node is most of a batch-1
call on a CPU (a node of this model computes a few hundred multiply-adds). The same network in
standard ONNX ops, with

* the three modality convolutions as one block-diagonal ``Conv`` (the zero blocks add exact
  zeros),
* ONNX's own ``Attention`` (opset 23) on 3-D inputs, which splits and merges the heads inside,
* the final layer's query computed for the last token only (as ``Transformer(last_only)``),
* both heads as one ``MatMul``,

has half the nodes (46 against 97 for the default network) and the same outputs to float32
rounding. :func:`supported` says which
networks it writes (the AI-IO transformer with a convolutional embedding, online, without the
drag prior, and ensembles of them); the exporter writes the others."""

from __future__ import annotations

import numpy as np

OPSET = 23
"""The ONNX opset of the compact graph (``Attention`` is standard from 23)."""


def supported(cfg) -> bool:
    """Whether :func:`build` writes the network of ``cfg`` (a ModelConfig)."""
    return (cfg.kind == "aiio" and cfg.backbone == "transformer" and cfg.embedding == "cnn"
            and cfg.physics == "none" and not cfg.dense)


class _Graph:
    """Nodes and initializers under construction; names made unique by a counter."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.inits: list = []
        self.n = 0

    def const(self, value, dtype=np.float32) -> str:
        from onnx import numpy_helper

        self.n += 1
        name = f"c{self.n}"
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype), name))
        return name

    def op(self, kind: str, *inputs: str, outputs: int = 1, **attrs) -> list[str]:
        from onnx import helper

        self.n += 1
        outs = [f"{kind.lower()}{self.n}_{i}" for i in range(outputs)]
        self.nodes.append(helper.make_node(kind, list(inputs), outs, **attrs))
        return outs

    def one(self, kind: str, *inputs: str, **attrs) -> str:
        return self.op(kind, *inputs, **attrs)[0]

    def linear(self, x: str, lin) -> str:
        """x @ Wᵀ + b of a ``torch.nn.Linear`` (or of a (weight, bias) pair)."""
        w, b = (_np(lin.weight), _np(lin.bias)) if hasattr(lin, "weight") else lin
        return self.one("Add", self.one("MatMul", x, self.const(w.T)), self.const(b))


def _np(t) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32)


def _member(g: _Graph, net, acc: str, gyr: str, rotor: str) -> tuple[str, str]:
    """(mean (B, 3), log σ (B, 3)) of one AI-IO network (an ``AIIONet`` in eval mode)."""
    cfg = net.cfg
    inputs = [acc, gyr]
    if net.rotor_norm is not None:
        w2 = g.one("Mul", rotor, rotor)
        if net.rotor_norm.collective:
            w2 = g.one("ReduceMean", w2, g.const([-1], np.int64), keepdims=1)
        inputs.append(g.one("Div", g.one("Sub", w2, g.const(_np(net.rotor_norm.mean))),
                            g.const(_np(net.rotor_norm.std))))
    branches = net.embed.branches
    ins = [b.in_channels for b in branches]
    outs = [b.out_channels for b in branches]
    k = cfg.kernel
    weight = np.zeros((sum(outs), sum(ins), k), np.float32)  # block-diagonal
    r = c = 0
    for b, i, o in zip(branches, ins, outs, strict=True):
        weight[r:r + o, c:c + i] = _np(b.weight)
        r, c = r + o, c + i
    bias = np.concatenate([_np(b.bias) for b in branches])
    x = g.one("Transpose", g.one("Concat", *inputs, axis=-1), perm=[0, 2, 1])
    x = g.one("Transpose", g.one("Conv", x, g.const(weight), g.const(bias), kernel_shape=[k]),
              perm=[0, 2, 1])
    if net.pe is not None:
        x = g.one("Add", x, g.const(_np(net.pe.pe[:cfg.window - k + 1])))
    layers = net.backbone.layers
    for j, layer in enumerate(layers):
        x = _layer(g, layer, x, last_only=j == len(layers) - 1)
    h = g.one("Squeeze", x, g.const([1], np.int64))  # (B, 1, d) → (B, d)
    wv, ws = _np(net.head_v.weight), _np(net.head_sigma.weight)
    heads = g.linear(h, (np.concatenate([wv, ws]), np.concatenate([_np(net.head_v.bias),
                                                                   _np(net.head_sigma.bias)])))
    mean, logsig = g.op("Split", heads, g.const([3, 3], np.int64), axis=-1, outputs=2)
    return mean, g.one("Max", logsig, g.const(np.float32(cfg.logsig_min)))


def _layer(g: _Graph, layer, x: str, last_only: bool) -> str:
    """One post-LN encoder layer (``layers.EncoderLayer``): (B, T, d) → (B, T, d), or (B, 1, d)
    for the last token only."""
    d = layer.in_proj.weight.shape[1]
    w, b = _np(layer.in_proj.weight), _np(layer.in_proj.bias)
    if last_only:
        kv = g.linear(x, (w[d:], b[d:]))
        k, v = g.op("Split", kv, g.const([d, d], np.int64), axis=-1, outputs=2)
        x = g.one("Slice", x, g.const([-1], np.int64), g.const([np.iinfo(np.int64).max],
                                                                np.int64),
                  g.const([1], np.int64))
        q = g.linear(x, (w[:d], b[:d]))
    else:
        q, k, v = g.op("Split", g.linear(x, (w, b)), g.const([d, d, d], np.int64), axis=-1,
                       outputs=3)
    a = g.one("Attention", q, k, v, q_num_heads=layer.heads, kv_num_heads=layer.heads)
    x = _norm(g, g.one("Add", x, g.linear(a, layer.out_proj)), layer.norm1)
    y = g.linear(g.one("Relu", g.linear(x, layer.linear1)), layer.linear2)
    return _norm(g, g.one("Add", x, y), layer.norm2)


def _norm(g: _Graph, x: str, ln) -> str:
    return g.one("LayerNormalization", x, g.const(_np(ln.weight)), g.const(_np(ln.bias)),
                 axis=-1, epsilon=float(ln.eps))


def build(net, n_motors: int):
    """The ONNX model (``onnx.ModelProto``) of ``net`` (an AIIONet or an Ensemble of them, in
    eval mode, on the CPU): inputs acc, gyr (B, L, 3), rotor (B, L, n_motors) and q (B, L, 4)
    float32 (q unused: the interface of every aeroio export), outputs velocity and log_sigma
    (B, 3), B dynamic. An ensemble combines its members as ``models.ensemble`` does."""
    import onnx
    from onnx import TensorProto, helper

    members = list(net.members) if hasattr(net, "members") else [net]
    cfg = members[0].cfg
    if not supported(cfg):
        raise ValueError("the compact graph writes AI-IO transformers only")
    g = _Graph()
    L = cfg.window
    names = {"acc": 3, "gyr": 3, "rotor": n_motors, "q": 4}
    inputs = [helper.make_tensor_value_info(k, TensorProto.FLOAT, ["batch", L, c])
              for k, c in names.items()]
    outs = [_member(g, m, "acc", "gyr", "rotor") for m in members]
    if len(outs) == 1:
        mean, logsig = outs[0]
    else:  # μ = mean μ_k, σ² = mean σ_k² + mean (μ_k − μ)² (models.ensemble)
        def stack(xs: list[str]) -> str:
            return g.one("Concat", *[g.one("Unsqueeze", x, g.const([0], np.int64)) for x in xs],
                         axis=0)

        def average(x: str) -> str:
            return g.one("ReduceMean", x, g.const([0], np.int64), keepdims=0)

        two = g.const(np.float32(2.0))
        mu = stack([m for m, _ in outs])
        var = stack([g.one("Exp", g.one("Mul", s, two)) for _, s in outs])
        mean = average(mu)
        dev = g.one("Sub", mu, mean)
        v = g.one("Max", g.one("Add", average(var), average(g.one("Mul", dev, dev))),
                  g.const(np.float32(1e-12)))
        logsig = g.one("Mul", g.one("Log", v), g.const(np.float32(0.5)))
    for old, new in ((mean, "velocity"), (logsig, "log_sigma")):  # the outputs' names
        for node in g.nodes:
            for names in (node.input, node.output):
                for i, x in enumerate(names):
                    if x == old:
                        names[i] = new
    outputs = [helper.make_tensor_value_info(k, TensorProto.FLOAT, ["batch", 3])
               for k in ("velocity", "log_sigma")]
    graph = helper.make_graph(g.nodes, "aeroio", inputs, outputs, g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="aeroio")
    onnx.checker.check_model(model)
    return model


def cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS has one): onnxruntime's own
    default counts the machine's cores, and two threads on one allowed core ran the batched
    network 60 % slower than one (docs/results.md)."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def session(model, threads: int | None = 1):
    """An onnxruntime CPU session of ``model`` (an ``onnx.ModelProto`` or a file path) with
    ``threads`` intra-op threads (None: :func:`cpus`), run sequentially. onnxruntime's fusion of
    Add and LayerNormalization into SkipLayerNormalization is left out: it makes this small
    network slower (p50 0.168 → 0.138 ms per window without it, batch 1, one thread;
    docs/results.md)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = cpus() if threads is None else threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    src = model if isinstance(model, str) else model.SerializeToString()
    return ort.InferenceSession(src, opts, providers=["CPUExecutionProvider"],
                                disabled_optimizers=["SkipLayerNormFusion"])
