"""Attribution-based pruning of a trained TravKAN: inputs, hidden nodes and edges, by mask.

Scores follow pykan's ``MultKAN.attribute`` (KAN 2.0, eq. 9), propagated back from the output:
an edge's score is its output's score times std(phi_edge) / (std(node sum) + 1e-4), and a node's
score is the sum of its outgoing edges' scores. The output here is the margin
m = logit1 - logit0 (the only quantity argmax, softmax and both AUCs depend on), so the two
output edges of hidden node j count as one edge g_j = phi_j1 - phi_j0 with score
std(g_j) / (std(m) + 1e-4). Pruning follows pykan's ``prune``: nodes (and inputs) at or below
the node threshold go first, scores are recomputed, then edges at or below the edge threshold.
Everything is a mask, so the pruned model stays a TravKAN checkpoint; the IR drops masked edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .kan import TravKAN

STD_FLOOR = 1e-4  # pykan: 1 / (subnode_actscale + 1e-4)


@dataclass(frozen=True)
class Attribution:
    """Scores on the margin form: inputs [d], hidden nodes [H] (= their margin edge), edges [d, H]."""

    inputs: torch.Tensor
    hidden: torch.Tensor
    edges: torch.Tensor


@torch.no_grad()
def attribute(model: TravKAN, x: torch.Tensor) -> Attribution:
    """pykan's propagated scores on raw features x, with the margin as the single output."""
    z = model.normalize(x)
    first = model.layers[0].edge_values(z)  # [B, d, H]
    h = first.sum(dim=1)
    second = model.layers[1].edge_values(h)  # [B, H, 2]
    g = second[:, :, 1] - second[:, :, 0]  # margin edges [B, H]
    hidden = g.std(dim=0) / (g.sum(dim=1).std() + STD_FLOOR)
    edges = first.std(dim=0) * (hidden / (h.std(dim=0) + STD_FLOOR)).unsqueeze(0)
    return Attribution(edges.sum(dim=1), hidden, edges)


@dataclass(frozen=True)
class PruneReport:
    inputs_kept: int
    hidden_kept: int
    edges_kept: tuple[int, int]  # unmasked edges of layer 0 and layer 1

    def to_dict(self) -> dict:
        return {"inputs_kept": self.inputs_kept, "hidden_kept": self.hidden_kept, "edges_kept": list(self.edges_kept)}


@torch.no_grad()
def prune(model: TravKAN, x: torch.Tensor, input_threshold: float, node_threshold: float,
          edge_threshold: float) -> PruneReport:
    """Mask, in place, what scores at or below the thresholds on x (pykan keeps score > threshold)."""
    first, second = model.layers
    scores = attribute(model, x)
    first.mask[scores.inputs <= input_threshold, :] = 0.0
    _drop_hidden(model, scores.hidden <= node_threshold)
    scores = attribute(model, x)
    first.mask[scores.edges <= edge_threshold] = 0.0
    _drop_hidden(model, scores.hidden <= edge_threshold)  # the margin edge of a hidden node
    _drop_hidden(model, (first.mask == 0).all(dim=0) | (second.mask == 0).all(dim=1))  # dead ends
    return PruneReport(int((first.mask != 0).any(dim=1).sum()), int((second.mask != 0).any(dim=1).sum()),
                       (int((first.mask != 0).sum()), int((second.mask != 0).sum())))


def _drop_hidden(model: TravKAN, dead: torch.Tensor) -> None:
    """Mask every edge into and out of the hidden nodes flagged in dead [H]."""
    model.layers[0].mask[:, dead] = 0.0
    model.layers[1].mask[dead, :] = 0.0
