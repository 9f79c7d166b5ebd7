#!/usr/bin/python3
"""PyTorch peer for coamd's end-to-end benchmarks (issue 5).

Plain PyTorch versions of the same networks at the same shapes, written from the model spec:
the three-stream autoencoder training step (forward, three-stream loss, backward, AdamW) for the
tiny / small / paper presets, one DiT-style adaLN transformer block forward + backward, and one
generator training step (masked transformer + flow head on the masked tokens x4, AdamW).
Prints one JSON object per measurement, with the settings it ran with. scripts/bench_e2e.sh runs
it at each thread count it tries and compares coamd against the fastest.

Usage: /usr/bin/python3 benchmarks/peer/pytorch_peer.py [--quick] [--only ae|block|generator] [--presets a,b]
       [--torch-threads N]
"""
import argparse
import json
import os
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

import openblas_info

# CoAMD's bone reference of each SMPL-22 joint (spine3 = 9 is its own reference, bone 0).
BONE_REF = [3, 0, 0, 6, 1, 2, 9, 4, 5, 9, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]

AE_PRESETS = {  # width = latent; batch as in the peer table of opencl-notes.md
    "tiny": dict(width=64, batch=64),
    "small": dict(width=256, batch=64),
    "paper": dict(width=512, batch=16),
}


class ResBlock(nn.Module):
    def __init__(self, width, dilation, dropout):
        super().__init__()
        self.conv1 = nn.Conv1d(width, width, 3, padding=dilation, dilation=dilation)
        self.conv2 = nn.Conv1d(width, width, 1)
        self.drop = nn.Dropout(dropout)

    def forward(self, x):
        return x + self.drop(self.conv2(F.relu(self.conv1(F.relu(x)))))


def resnet(width, dropout):
    return nn.Sequential(*[ResBlock(width, d, dropout) for d in (9, 3, 1)])


class AutoEncoder(nn.Module):
    def __init__(self, width, latent, dropout=0.2, channels=66):
        super().__init__()
        self.stems = nn.ModuleList([nn.Conv1d(channels, width, 3, padding=1) for _ in range(3)])
        enc = []
        for _ in range(2):
            enc += [nn.Conv1d(width, width, 4, stride=2, padding=1), resnet(width, dropout)]
        enc += [nn.Conv1d(width, latent, 3, padding=1)]
        self.encoder = nn.Sequential(*enc)
        dec = [nn.Conv1d(latent, width, 3, padding=1), nn.ReLU()]
        for _ in range(2):
            dec += [resnet(width, dropout), nn.Upsample(scale_factor=2, mode="nearest"),
                    nn.Conv1d(width, width, 3, padding=1)]
        dec += [nn.Conv1d(width, width, 3, padding=1), nn.ReLU(), nn.Conv1d(width, channels, 3, padding=1)]
        self.decoder = nn.Sequential(*dec)

    def forward(self, streams):  # streams: 3 x (B, 66, T)
        h = sum(stem(s) for stem, s in zip(self.stems, streams)) / 3.0
        return self.decoder(self.encoder(F.relu(h)))


def three_streams(x):  # x: (B, T, 66) -> joints, bones, motion, each (B, T, 66)
    b, t, _ = x.shape
    j = x.view(b, t, 22, 3)
    bones = (j - j[:, :, BONE_REF, :]).reshape(b, t, 66)
    motion = torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], dim=1)
    return x, bones, motion


def time_steps(step, warmup, repeats):
    for _ in range(warmup):
        step()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), min(times)


def bench_ae(name, quick):
    cfg = AE_PRESETS[name]
    torch.manual_seed(0)
    model = AutoEncoder(cfg["width"], cfg["width"])
    opt = torch.optim.AdamW(model.parameters(), lr=2e-4, betas=(0.9, 0.99), weight_decay=0.0)
    x = torch.randn(cfg["batch"], 64, 66)
    target = three_streams(x)

    def step():
        opt.zero_grad(set_to_none=False)
        streams = [s.transpose(1, 2) for s in three_streams(x)]
        recon = model(streams).transpose(1, 2)
        rj, rb, rm = three_streams(recon)
        loss = (F.l1_loss(rj, target[0]) + F.l1_loss(rb, target[1]) +
                F.l1_loss(rm[:, 1:], target[2][:, 1:]))
        loss.backward()
        opt.step()

    repeats = 3 if quick or name == "paper" else 10
    median, best = time_steps(step, 2, repeats)
    params = sum(p.numel() for p in model.parameters())
    return dict(stage="ae_train_step", preset=name, batch=cfg["batch"], window=64, params=params,
                median_ms=median, min_ms=best)


class AdaLNBlock(nn.Module):
    """DiT adaLN-Zero pre-norm block as in the spec (LN without affine, eps 1e-6)."""

    def __init__(self, width, heads, ffn):
        super().__init__()
        self.heads = heads
        self.ada = nn.Linear(width, 6 * width)
        self.q, self.k, self.v, self.o = (nn.Linear(width, width) for _ in range(4))
        self.fc1, self.fc2 = nn.Linear(width, ffn), nn.Linear(ffn, width)

    def forward(self, x, c, key_padding):  # x (B, L, W), c (B, W), key_padding (B, L) True = pad
        b, l, w = x.shape
        sa, ca, ga, sm, cm, gm = self.ada(F.silu(c)).unsqueeze(1).chunk(6, dim=-1)
        h = F.layer_norm(x, (w,), eps=1e-6) * (1 + ca) + sa
        q, k, v = (p(h).view(b, l, self.heads, -1).transpose(1, 2) for p in (self.q, self.k, self.v))
        att = (q @ k.transpose(-1, -2)) / (q.shape[-1] ** 0.5)
        att = att.masked_fill(key_padding[:, None, None, :], float("-inf")).softmax(-1)
        x = x + ga * self.o((att @ v).transpose(1, 2).reshape(b, l, w))
        h = F.layer_norm(x, (w,), eps=1e-6) * (1 + cm) + sm
        return x + gm * self.fc2(F.gelu(self.fc1(h), approximate="tanh"))


BLOCK_PRESETS = {
    "tiny": dict(width=128, heads=4, batch=32),
    "small": dict(width=384, heads=6, batch=32),
    "paper": dict(width=1024, heads=16, batch=32),
}


def bench_block(name, quick):
    cfg = BLOCK_PRESETS[name]
    torch.manual_seed(0)
    w = cfg["width"]
    block = AdaLNBlock(w, cfg["heads"], 4 * w)
    x = torch.randn(cfg["batch"], 49, w, requires_grad=True)
    c = torch.randn(cfg["batch"], w, requires_grad=True)
    lengths = torch.randint(10, 50, (cfg["batch"],))
    pad = torch.arange(49)[None, :] >= lengths[:, None]
    g = torch.randn(cfg["batch"], 49, w)

    def step():
        block.zero_grad(set_to_none=False)
        x.grad = None
        (block(x, c, pad) * g).sum().backward()

    median, best = time_steps(step, 2, 3 if quick else 10)
    return dict(stage="transformer_block_fwd_bwd", preset=name, batch=cfg["batch"], tokens=49,
                width=w, heads=cfg["heads"], median_ms=median, min_ms=best)


GENERATOR_PRESETS = {  # as models::GeneratorConfig::preset; batch as in opencl-notes.md
    "tiny": dict(latent=64, width=128, layers=2, heads=4, head_width=128, head_blocks=3, text=64, batch=32),
    "small": dict(latent=256, width=384, layers=4, heads=6, head_width=512, head_blocks=6, text=256, batch=32),
    "paper": dict(latent=512, width=1024, layers=6, heads=16, head_width=1792, head_blocks=16, text=512, batch=8),
}


class FlowHead(nn.Module):
    """SimpleMLPAdaLN as in the spec: time MLP + condition Linear, residual adaLN MLP blocks."""

    def __init__(self, channels, cond, width, blocks):
        super().__init__()
        self.inp = nn.Linear(channels, width)
        self.time = nn.Sequential(nn.Linear(256, width), nn.SiLU(), nn.Linear(width, width))
        self.cond = nn.Linear(cond, width)
        self.norms = nn.ModuleList(nn.LayerNorm(width, eps=1e-6) for _ in range(blocks))
        self.adas = nn.ModuleList(nn.Linear(width, 3 * width) for _ in range(blocks))
        self.mlps = nn.ModuleList(nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))
                                  for _ in range(blocks))
        self.final_ada = nn.Linear(width, 2 * width)
        self.out = nn.Linear(width, channels)

    def forward(self, x, t, z):
        freqs = torch.exp(-torch.log(torch.tensor(10000.0)) * torch.arange(128) / 128)
        angle = t[:, None] * freqs[None]
        y = self.time(torch.cat([torch.cos(angle), torch.sin(angle)], -1)) + self.cond(z)
        sy = F.silu(y)
        x = self.inp(x)
        for norm, ada, mlp in zip(self.norms, self.adas, self.mlps):
            shift, scale, gate = ada(sy).chunk(3, dim=-1)
            x = x + gate * mlp(norm(x) * (1 + scale) + shift)
        shift, scale = self.final_ada(sy).chunk(2, dim=-1)
        return self.out(F.layer_norm(x, (x.shape[-1],), eps=1e-6) * (1 + scale) + shift)


def bench_generator(name, quick):
    """One training step: masking, transformer, flow head on the masked tokens x4, AdamW."""
    cfg = GENERATOR_PRESETS[name]
    torch.manual_seed(0)
    D, W, L, B = cfg["latent"], cfg["width"], 49, cfg["batch"]
    inp, cond = nn.Linear(D, W), nn.Linear(cfg["text"], W)
    blocks = nn.ModuleList(AdaLNBlock(W, cfg["heads"], 4 * W) for _ in range(cfg["layers"]))
    head = FlowHead(D, W, cfg["head_width"], cfg["head_blocks"])
    mask_token = nn.Parameter(torch.zeros(D))
    modules = nn.ModuleList([inp, cond, blocks, head])
    params = list(modules.parameters()) + [mask_token]
    opt = torch.optim.AdamW(params, lr=2e-4, betas=(0.9, 0.99), weight_decay=1e-5)
    latents, text = torch.randn(B, L, D), torch.randn(B, cfg["text"])
    lengths = torch.randint(10, 50, (B,))
    valid = torch.arange(L)[None, :] < lengths[:, None]
    pe = torch.zeros(L, W)
    pos = torch.arange(L)[:, None].float()
    div = torch.exp(torch.arange(0, W, 2).float() * (-torch.log(torch.tensor(10000.0)) / W))
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)

    def step():
        opt.zero_grad(set_to_none=False)
        ratio = torch.cos(torch.rand(B) * torch.pi / 2)
        n = (lengths * ratio).round().clamp(min=1)
        order = torch.rand(B, L).masked_fill(~valid, 2.0).argsort(-1).argsort(-1)
        masked = order < n[:, None]
        x = torch.where(masked[..., None], mask_token.expand(B, L, D), latents * valid[..., None])
        h = F.dropout(inp(x) + pe, 0.2)
        c = cond(text * (torch.rand(B, 1) >= 0.1))
        for block in blocks:
            h = block(h, c, ~valid)
        z, x1 = h[masked].repeat(4, 1), latents[masked].repeat(4, 1)
        t, x0 = torch.rand(z.shape[0]), torch.randn_like(x1)
        v = head(t[:, None] * x1 + (1 - t[:, None]) * x0, t, z)
        F.mse_loss(v, x1 - x0).backward()
        opt.step()

    median, best = time_steps(step, 2, 3 if quick or name == "paper" else 10)
    return dict(stage="generator_train_step", preset=name, batch=B, tokens=L,
                params=sum(p.numel() for p in params), median_ms=median, min_ms=best)


# Every network the harness times: kind -> (benchmark function, its presets). A later network
# (flow head, recognizer, ...) is one more entry; each result names its "stage" and "preset",
# which scripts/bench_e2e.sh matches with coamd's e2e_<stage>/<preset>/coamd benchmark.
NETWORKS = {
    "ae": (bench_ae, AE_PRESETS),
    "block": (bench_block, BLOCK_PRESETS),
    "generator": (bench_generator, GENERATOR_PRESETS),
}


def blas_info():
    """The OpenBLAS PyTorch calls (its BLAS_INFO=generic build loads libblas.so.3 = OpenBLAS)."""
    try:
        return "%s, core type %s" % tuple(openblas_info.describe().split("|"))
    except (OSError, AttributeError):
        return "not OpenBLAS"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", choices=sorted(NETWORKS))
    parser.add_argument("--presets", default="tiny,small,paper")
    parser.add_argument("--torch-threads", type=int, default=0,
                        help="torch.set_num_threads(N) first; 0 keeps PyTorch's default")
    args = parser.parse_args()
    default_threads = torch.get_num_threads()
    if args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    for name in args.presets.split(","):
        for kind, (fn, presets) in NETWORKS.items():
            if (args.only and args.only != kind) or name not in presets:
                continue
            result = fn(name, args.quick)
            result.update(peer="pytorch " + torch.__version__, torch_threads=torch.get_num_threads(),
                          openblas_threads=threads, default_threads=default_threads, blas=blas_info())
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
