#!/usr/bin/env python3
"""The pydantic readers and the sklearn metrics against the hand-written code they replaced.

Loads ``model/training.py``'s recipe reader, ``ir/manifest.py``'s manifest reader and
``model/metrics.py`` as they were at git revision REV (default e8a942e, the last main before the
replacement) and compares them with this checkout's: the recipe reader on random TOML key sets, the
manifest reader on randomly mutated goldens (tests/golden/tiny_*.json), the metrics on random score
sets (values, then ROC AUC + balanced accuracy timed side by side on one core).

    taskset -c 0 python scripts/library_differential.py [REV]
"""

from __future__ import annotations

import copy
import json
import random
import subprocess
import sys
import timeit
import types
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))  # the hostile suite's JSON walker

from _hostile import json_paths  # noqa: E402

from travkan_codegen.errors import InputError  # noqa: E402
from travkan_codegen.ir.manifest import IR  # noqa: E402
from travkan_codegen.model import metrics as new_metrics  # noqa: E402
from travkan_codegen.model import training  # noqa: E402


def old_module(rev: str, path: str, name: str, package: str) -> types.ModuleType:
    """``path`` as it was at ``rev``, imported as a module of ``package`` (its relative imports resolve)."""
    src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    mod = types.ModuleType(f"{package}.{name}")
    mod.__package__, mod.__file__ = package, str(REPO / path)
    sys.modules[mod.__name__] = mod
    exec(compile(src, f"{rev}:{path}", "exec"), mod.__dict__)  # noqa: S102 (this repository's own history)
    return mod


def outcome(fn) -> str:
    try:
        value = fn()
        return "OK " + (json.dumps(value.to_dict(), sort_keys=True, default=str) if hasattr(value, "to_dict") else "")
    except InputError as exc:
        return str(exc)
    except Exception as exc:  # noqa: BLE001 (a reader that raises anything else is the finding)
        return f"CRASH {type(exc).__name__}"


def value(rng: random.Random):
    return rng.choice([rng.randint(-10**6, 10**12), rng.uniform(-10, 10), float("nan"), float("inf"), 1e300, 2.5,
                       0.5, -0.0, True, "x", [1, 2], {"a": 1}, 0, 1, 5, 1e-3, 10**400, 2**1023, 7])


def recipes(rev: str, n: int = 30000) -> None:
    old = old_module(rev, "travkan_codegen/model/training.py", "old_training", "travkan_codegen.model")
    rng = random.Random(1)
    keys = [*training.TrainConfig.__dataclass_fields__, "junk", "Hidden", ""]
    differ = 0
    for _ in range(n):
        doc = {}
        for key in rng.sample(keys, rng.randint(0, 5)):
            if key == "stages":
                doc[key] = rng.choice([3, [], [{"grid": value(rng), "epochs": value(rng)} for _ in range(rng.randint(1, 3))],
                                       [{"grid": 4, "epochs": 1, "extra": value(rng)}], [{"grid": value(rng)}], [5]])
            elif key == "prune":
                doc[key] = rng.choice([1, None, {k: value(rng) for k in rng.sample(["epochs", "grid", "distill", "x"], 2)}])
            else:
                doc[key] = value(rng)
        differ += outcome(lambda: old.config_from_dict(doc, "W")) != outcome(lambda: training.config_from_dict(doc, "W"))
    print(f"recipes: {differ} of {n} random documents read differently")


def manifests(rev: str, per_golden: int = 4000) -> None:
    old = old_module(rev, "travkan_codegen/ir/manifest.py", "old_manifest", "travkan_codegen.ir")
    rng = random.Random(1)
    values = [None, True, 0, 1, -1, 2.5, 1e300, 10**400, "x", "", "a\nb", [], [1, 2], [1.0], {}, {"a": 1}, [[1.0, 2.0]],
              "pruned", "ppoly", {"i": 0, "j": 0, "kind": "pruned"}, float("inf"), "x" * 300, [0.0, 1.0, 2.0]]
    counts: dict[str, int] = {}
    for name in ("tiny_lite", "tiny_spline", "tiny_margin"):
        base = json.loads((REPO / "tests" / "golden" / f"{name}.json").read_text())
        paths = list(json_paths(base))[1:]
        for _ in range(per_golden):
            doc = copy.deepcopy(base)
            for _ in range(rng.choice([1, 1, 2])):
                path, node = rng.choice(paths), doc
                try:
                    for key in path[:-1]:
                        node = node[key]
                    node[path[-1]] = rng.choice(values)
                except (KeyError, IndexError, TypeError):
                    pass
            a = outcome(lambda: old.IR.from_dict(copy.deepcopy(doc), "M"))
            b = outcome(lambda: IR.from_dict(copy.deepcopy(doc), "M"))
            if a != b:
                kind = ("old accepts" if a.startswith("OK") else "old crashes" if a.startswith("CRASH") else "old refuses")
                kind += ", new " + ("accepts" if b.startswith("OK") else "refuses")
                counts[kind] = counts.get(kind, 0) + 1
    print(f"manifests: of {3 * per_golden} mutated goldens, read differently: {counts or 'none'}")


def metrics(rev: str) -> None:
    old = old_module(rev, "travkan_codegen/model/metrics.py", "old_metrics", "travkan_codegen.model")
    rng = np.random.default_rng(0)
    worst: dict[str, float] = {}
    for trial in range(300):
        n = int(rng.integers(2, 3000))
        y = rng.integers(0, 2, n)
        if y.min() == y.max():
            continue
        s = rng.normal(size=n) + y * rng.uniform(0, 2)
        s = np.round(s * 2) / 2 if trial % 3 == 0 else s  # ties
        for name, arg in (("roc_auc", s), ("average_precision", s), ("balanced_accuracy", s > 0.3),
                          ("mean_iou", s > 0.3), ("f1_traversable", s > 0.3)):
            diff = abs(getattr(old, name)(y, arg) - getattr(new_metrics, name)(y, arg))
            worst[name] = max(worst.get(name, 0.0), diff)
    print("metrics: max |old - new| over 300 random score sets: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    for n in (2_000, 20_000, 100_000):
        y, s = rng.integers(0, 2, n), rng.normal(size=n)
        s = s + y
        ms = {label: 1e3 * min(timeit.repeat(lambda m=mod: (m.roc_auc(y, s), m.balanced_accuracy(y, s > 0)),
                                             number=10, repeat=5)) / 10
              for label, mod in (("hand-written", old), ("sklearn", new_metrics))}
        print(f"  ROC AUC + balanced accuracy, {n:>7,} rows: hand-written {ms['hand-written']:.2f} ms, "
              f"sklearn {ms['sklearn']:.2f} ms ({ms['sklearn'] / ms['hand-written']:.2f}x)")


if __name__ == "__main__":
    rev = sys.argv[1] if len(sys.argv) > 1 else "e8a942e"
    recipes(rev)
    manifests(rev)
    metrics(rev)
