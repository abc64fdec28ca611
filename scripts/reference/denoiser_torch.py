"""PyTorch eager replica of giraf's denoiser (crates/giraf-core/src/model/denoiser.rs, film.rs) and its training
step, for the trainer benchmark only (`giraf bench train --reference`). Never a dependency of
the crate or its tests.

Same modules, shapes and parameter count as the Rust network for a given shape (the script
prints its count so the caller can check it), the same masked per-group x0 loss, Adam, dropout
on the same four places as burn's pre-norm TransformerEncoderLayer. Inputs are random tensors
of the training batch's shapes: this times the network and the optimiser, not data loading.

Usage: python denoiser_torch.py SHAPE_JSON  (prints one JSON line of results)
SHAPE_JSON: {"d_model", "n_layers", "n_heads", "d_ff", "dropout", "window_frames", "body_width",
"object_width", "text_dim", "object_shape_dim", "geometry_dim", "condition_tokens",
"groups": [[offset, len, weight, mask], ...], "batch": B, "train_steps": N, "warmup": N,
"ddim_steps": N, "threads": N, "lr": x}
"""
import json
import math
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class EncoderLayer(nn.Module):
    """burn-nn TransformerEncoderLayer with norm_first = true (its norm_2 runs before the
    attention, norm_1 before the feed-forward), GELU, dropout on the attention weights, after
    attention, inside the feed-forward and after it."""

    def __init__(self, d, heads, d_ff, p):
        super().__init__()
        self.heads, self.p = heads, p
        self.query, self.key, self.value, self.output = (nn.Linear(d, d) for _ in range(4))
        self.linear_inner, self.linear_outer = nn.Linear(d, d_ff), nn.Linear(d_ff, d)
        self.norm_1, self.norm_2 = nn.LayerNorm(d, eps=1e-5), nn.LayerNorm(d, eps=1e-5)

    def forward(self, x):
        b, t, d = x.shape
        h = self.norm_2(x)
        split = lambda y: y.view(b, t, self.heads, d // self.heads).transpose(1, 2)
        q, k, v = split(self.query(h)), split(self.key(h)), split(self.value(h))
        w = torch.softmax(q @ k.transpose(-1, -2) / math.sqrt(d // self.heads), dim=-1)
        w = F.dropout(w, self.p, self.training)
        a = self.output((w @ v).transpose(1, 2).reshape(b, t, d))
        x = x + F.dropout(a, self.p, self.training)
        f = self.linear_outer(F.dropout(F.gelu(self.linear_inner(self.norm_1(x))), self.p, self.training))
        return x + F.dropout(f, self.p, self.training)


class Denoiser(nn.Module):
    def __init__(self, s):
        super().__init__()
        d, bw, ow = s["d_model"], s["body_width"], s["object_width"]
        self.s, self.d, self.bw, self.ow = s, d, bw, ow
        self.body_in = nn.Linear(2 * bw + 1, d)
        self.object_project = nn.Linear(2 * ow, d)
        self.locomotion = nn.Parameter(torch.randn(d) * 0.02)
        self.frame_position = nn.Parameter(torch.randn(s["window_frames"], d) * 0.02)
        self.step_mlp_in, self.step_mlp_out = nn.Linear(d, d), nn.Linear(d, d)
        self.text_in = nn.Linear(s["text_dim"], d)
        self.null_text = nn.Parameter(torch.randn(d) * 0.02)
        self.object_distances_in = nn.Linear(s["object_shape_dim"], d)
        self.object_geometry_in = nn.Linear(s["geometry_dim"], d)
        self.no_object = nn.Parameter(torch.randn(d) * 0.02)
        self.condition_type = nn.Parameter(torch.randn(s["condition_tokens"], d) * 0.02)
        self.films = nn.ModuleList(nn.Linear(d, 2 * d) for _ in range(s["n_layers"]))
        for f in self.films:
            nn.init.zeros_(f.weight)
            nn.init.zeros_(f.bias)
        self.layers = nn.ModuleList(EncoderLayer(d, s["n_heads"], s["d_ff"], s["dropout"]) for _ in range(s["n_layers"]))
        self.norm_out = nn.LayerNorm(d)
        self.head = nn.Linear(d, bw + ow)

    def step_embedding(self, steps):
        half = self.d // 2
        freq = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float64) / half)
        a = steps.double()[:, None] * freq[None]
        return torch.cat([a.cos(), a.sin()], 1).float()

    def forward(self, noisy, steps, known, known_mask, loco, text, keep, od, geom, has):
        b, t, w = noisy.shape
        bw, ow, c = self.bw, self.ow, self.s["condition_tokens"]
        frames = self.body_in(torch.cat([noisy[..., :bw], known[..., :bw], known_mask], 2)) + self.frame_position[:t]
        e = self.object_project(torch.cat([noisy[..., bw:], known[..., bw:]], 2))
        film_in = e * (1 - loco) + self.locomotion * loco
        step = self.step_mlp_out(F.silu(self.step_mlp_in(self.step_embedding(steps))))
        txt = self.text_in(text) * keep + self.null_text * (1 - keep)
        obj = (self.object_distances_in(od) + self.object_geometry_in(geom)) * has + self.no_object * (1 - has)
        h = torch.cat([torch.stack([step, txt, obj], 1) + self.condition_type, frames], 1)
        for film, layer in zip(self.films, self.layers):
            gb = film(film_in)
            fr = h[:, c:]
            fr = fr + fr * gb[..., : self.d] + gb[..., self.d :]
            h = layer(torch.cat([h[:, :c], fr], 1))
        anchor = (known * known_mask).sum(1, keepdim=True) / known_mask.sum(1, keepdim=True).clamp_min(1.0)
        return self.head(self.norm_out(h[:, c:])) + anchor


def x0_loss(groups, pred, target, valid, interaction, has_obj):
    sq = (pred - target) ** 2
    total = 0.0
    for offset, length, weight, mask in groups:
        m = {"valid": valid, "interaction": interaction * valid, "object": has_obj.expand_as(valid) * valid}[mask]
        per_frame = sq[..., offset : offset + length].mean(2, keepdim=True)
        total = total + weight * (per_frame * m).sum() / m.sum().clamp_min(1.0)
    return total


def inputs(s, b, g):
    t, w = s["window_frames"], s["body_width"] + s["object_width"]
    n = lambda *shape: torch.randn(*shape, generator=g)
    known_mask = torch.zeros(b, t, 1)
    known_mask[:, :1] = 1
    loco = (torch.rand(b, t, 1, generator=g) < 0.3).float()
    return dict(noisy=n(b, t, w), steps=torch.randint(0, 1000, (b,), generator=g), known=n(b, t, w) * known_mask, known_mask=known_mask,
                loco=loco, text=n(b, s["text_dim"]), keep=torch.ones(b, 1), od=n(b, s["object_shape_dim"]), geom=n(b, s["geometry_dim"]), has=torch.ones(b, 1))


def main():
    s = json.loads(sys.argv[1])
    torch.set_num_threads(s["threads"])
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    model = Denoiser(s)
    params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.Adam(model.parameters(), lr=s["lr"])
    b = s["batch"]
    x = inputs(s, b, g)
    target = torch.randn(b, s["window_frames"], s["body_width"] + s["object_width"], generator=g)
    valid, interaction, has_obj = torch.ones(b, s["window_frames"], 1), 1 - x["loco"], torch.ones(b, 1, 1)

    def train_step():
        opt.zero_grad(set_to_none=True)
        loss = x0_loss(s["groups"], model(**x), target, valid, interaction, has_obj)
        loss.backward()
        opt.step()
        return loss.item()

    model.train()
    for _ in range(s["warmup"]):
        train_step()
    t0 = time.perf_counter()
    for _ in range(s["train_steps"]):
        train_step()
    train_secs = time.perf_counter() - t0

    # A guided DDIM step: one denoiser call on the conditional + unconditional pair, the guidance
    # mix and the η = 0 update.
    model.eval()
    gx = inputs(s, 2, g)
    gx["keep"] = torch.tensor([[1.0], [0.0]])
    xt = gx["noisy"][:1].clone()
    with torch.inference_mode():
        def ddim_step(xt):
            gx["noisy"] = torch.cat([xt, xt], 0)
            out = model(**gx)
            x0 = out[1:] + (out[:1] - out[1:]) * 2.0
            ab, ab_next = 0.5, 0.6
            eps = (xt - x0 * math.sqrt(ab)) / math.sqrt(1 - ab)
            return x0 * math.sqrt(ab_next) + eps * math.sqrt(1 - ab_next)
        for _ in range(5):
            xt = ddim_step(xt)
        t0 = time.perf_counter()
        for _ in range(s["ddim_steps"]):
            xt = ddim_step(xt)
        ddim_secs = time.perf_counter() - t0
    print(json.dumps({
        "torch": torch.__version__, "threads": torch.get_num_threads(), "parameters": params,
        "train_windows_per_sec": b * s["train_steps"] / train_secs, "train_step_ms": 1e3 * train_secs / s["train_steps"],
        "guided_ddim_step_ms": 1e3 * ddim_secs / s["ddim_steps"],
    }))


if __name__ == "__main__":
    main()
