"""A small decoder-only transformer (GPT-2 style), the trunk of MAIGDT and DT.

The caller embeds its tokens (states, actions, returns, hindsight vectors)
into ``embed``-dim vectors and adds its own positional or timestep
embeddings; :class:`GPT` runs ``layers`` pre-LayerNorm blocks of causal
self-attention and a 4x MLP (GELU), with dropout, and a final LayerNorm.

Shapes: tokens (B, L, E) -> (B, L, E); position l attends to positions <= l
only (``scaled_dot_product_attention(..., is_causal=True)``), so an output
never depends on a later token.  Right padding is therefore harmless: a valid
token never attends to the padding after it, and the caller masks the padded
outputs out of its loss.

Key-value cache (incremental inference): ``forward(x, cache=KVCache())``
appends the keys and values of the new tokens of every layer to the cache,
so feeding a sequence in pieces gives the outputs of one full pass (tested).
It is exact only while the context grows; a sliding window (dropping the
oldest token) or a changed earlier token invalidates it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn
from torch.nn import functional as F


@dataclass
class KVCache:
    """Per-layer keys and values of the tokens seen so far: each (B, H, L, E / H)."""

    keys: list[torch.Tensor] = field(default_factory=list)
    values: list[torch.Tensor] = field(default_factory=list)

    @property
    def length(self) -> int:
        return 0 if not self.keys else int(self.keys[0].shape[2])


class CausalSelfAttention(nn.Module):
    """Multi-head causal self-attention, (B, L, E) -> (B, L, E)."""

    def __init__(self, embed: int, heads: int, dropout: float):
        super().__init__()
        if embed % heads:
            raise ValueError(f"embed ({embed}) must be a multiple of heads ({heads})")
        self.heads, self.dropout = heads, dropout
        self.qkv = nn.Linear(embed, 3 * embed)
        self.proj = nn.Linear(embed, embed)
        self.resid_drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, cache: KVCache | None = None, layer: int = 0,
                last_only: bool = False) -> torch.Tensor:
        """(B, m, E) -> (B, m, E), or (B, 1, E) for the last token alone with ``last_only``."""
        b, m, e = x.shape
        q, k, v = self.qkv(x).view(b, m, 3, self.heads, e // self.heads).permute(2, 0, 3, 1, 4)  # (B, H, m, e/H)
        if last_only:  # the last token attends to every token: no mask needed
            q, m = q[:, :, -1:], 1
        past = 0
        if cache is not None:
            if layer < len(cache.keys):
                past = cache.keys[layer].shape[2]
                k = torch.cat([cache.keys[layer], k], dim=2)
                v = torch.cat([cache.values[layer], v], dim=2)
                cache.keys[layer], cache.values[layer] = k, v
            else:
                cache.keys.append(k)
                cache.values.append(v)
        p = self.dropout if self.training else 0.0
        if last_only or (past > 0 and m == 1):  # one query that may attend to every key
            y = F.scaled_dot_product_attention(q, k, v, dropout_p=p)
        elif past == 0:
            y = F.scaled_dot_product_attention(q, k, v, dropout_p=p, is_causal=True)
        else:  # new token i sits at position past + i: is_causal would align the mask top-left, wrongly
            allowed = torch.ones(m, past + m, dtype=torch.bool, device=x.device).tril(diagonal=past)
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed, dropout_p=p)
        return self.resid_drop(self.proj(y.transpose(1, 2).reshape(b, m, e)))


class Block(nn.Module):
    """Pre-LayerNorm transformer block: x + attn(LN(x)), then x + MLP(LN(x))."""

    def __init__(self, embed: int, heads: int, dropout: float):
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(embed), nn.LayerNorm(embed)
        self.attn = CausalSelfAttention(embed, heads, dropout)
        self.mlp = nn.Sequential(nn.Linear(embed, 4 * embed), nn.GELU(), nn.Linear(4 * embed, embed),
                                 nn.Dropout(dropout))

    def forward(self, x: torch.Tensor, cache: KVCache | None = None, layer: int = 0,
                last_only: bool = False) -> torch.Tensor:
        x = (x[:, -1:] if last_only else x) + self.attn(self.ln1(x), cache, layer, last_only)
        return x + self.mlp(self.ln2(x))


class GPT(nn.Module):
    """``layers`` causal blocks over caller-embedded tokens: (B, L, E) -> (B, L, E).

    Dropout is applied to the input embeddings (as GPT-2 does), inside every
    block and not after the final LayerNorm.  Linear weights start at N(0, 0.02),
    biases at 0 (GPT-2's initialisation).
    """

    def __init__(self, embed: int = 128, layers: int = 3, heads: int = 1, dropout: float = 0.1):
        super().__init__()
        if embed < 1 or layers < 1 or heads < 1 or not 0.0 <= dropout < 1.0:
            raise ValueError(f"GPT needs embed, layers, heads >= 1 and dropout in [0, 1); got {embed}, {layers}, "
                             f"{heads}, {dropout}")
        self.embed = embed
        self.drop = nn.Dropout(dropout)
        self.blocks = nn.ModuleList(Block(embed, heads, dropout) for _ in range(layers))
        self.ln_f = nn.LayerNorm(embed)
        for mod in self.modules():
            if isinstance(mod, nn.Linear):
                nn.init.normal_(mod.weight, std=0.02)
                nn.init.zeros_(mod.bias)

    def forward(self, x: torch.Tensor, cache: KVCache | None = None, last_only: bool = False) -> torch.Tensor:
        """Outputs for the tokens x (B, m, E); with ``cache``, x continues the cached sequence.

        ``last_only``: the output of the last token alone, (B, 1, E), as from a full pass; the
        last block then computes attention and MLP for that token only (inference: about a
        quarter less work with 3 blocks).  Not with a cache."""
        if last_only and cache is not None:
            raise ValueError("GPT: last_only and a cache are not combined")
        x = self.drop(x)
        for i, block in enumerate(self.blocks):
            x = block(x, cache, i, last_only and i == len(self.blocks) - 1)
        return self.ln_f(x)
