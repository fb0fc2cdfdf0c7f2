"""``travkan-codegen export``: emit C or NumPy for the spline (exact) or lite (symbolic) form."""

from __future__ import annotations

import argparse

from .. import api
from ..emit import PRECISIONS, TARGETS
from ..emit.inputs import resolve
from ..ir.manifest import DEFAULT_OOD, OOD_POLICIES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="emit dependency-free C (NAME.c/.h) or NumPy (NAME.py) for a model",
                       description="Generate code from the trained model (--form spline, exact) or its "
                       "symbolic manifest (--form lite). Without --model/--lite the packaged default model is used.")
    p.add_argument("--target", required=True, choices=TARGETS, help="c: NAME.c + NAME.h; numpy: NAME.py")
    p.add_argument("--form", choices=("lite", "spline"), default="lite", help="lite (symbolic, default) or spline (exact)")
    p.add_argument("--model", help="trained checkpoint (.pt); default: the packaged default model")
    p.add_argument("--lite", help="symbolic IR manifest (lite.json); default: the packaged one")
    p.add_argument("--name", help="C identifier prefixing every symbol (default travkan_lite / travkan_spline; "
                   "travkan_lite_fixed with --precision fixed)")
    p.add_argument("--precision", choices=PRECISIONS, default="float",
                   help="float: float32 and float64 entry points (default); fixed: integer arithmetic only "
                   "(int16 inputs, NAME_q_batch; the lite form; docs/fixed-point.md)")
    p.add_argument("--out", default="generated", help="output directory (default: generated/)")
    p.add_argument("--selftest-vectors", type=int, default=8, help="golden vectors embedded for NAME_selftest (default 8)")
    p.add_argument("--spline-eval", choices=("auto", "basis", "ppoly"), default="auto",
                   help="C spline layers: de Boor bases (basis, smallest), per-span polynomials (ppoly, fastest, "
                   "larger tables) or auto (ppoly only where tables at most double: narrow layers)")
    p.add_argument("--ood", choices=OOD_POLICIES, default=DEFAULT_OOD,
                   help="a cell whose normalised input lies beyond the model's training domain by more than its "
                   "margin: unknown = never traversable in NAME_classify_f32_batch / predict (default), decide = "
                   "decided like any other (flagged either way; the header states the choice as NAME_OOD_POLICY)")
    p.add_argument("--with-features", action="store_true",
                   help="also emit the C feature extractor FEATURES_NAME_features.c/.h (grid and normalisation baked in)")
    p.add_argument("--features-name", default="travkan", help="symbol prefix of the feature extractor (default travkan)")
    p.add_argument("--intensity-scale", type=float, help="--with-features: full scale of the robot's intensity "
                   "channel, baked into the extractor (default: the scale the model was trained at; another sensor "
                   "than the training one: README, a new sensor)")
    p.add_argument("--reflectivity-scale", type=float, help="--with-features: the same for the reflectivity channel")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src = resolve(args.model, args.lite, args.form)
    ir = src.spline_ir() if args.form == "spline" else src.lite_ir()
    paths = api.export(ir, args.target, args.out, args.name, precision=args.precision,
                       with_features=args.with_features, features_name=args.features_name,
                       selftest_vectors=args.selftest_vectors, spline_eval=args.spline_eval,
                       intensity_scale=args.intensity_scale, reflectivity_scale=args.reflectivity_scale, ood=args.ood)
    if not args.quiet:
        for p in paths:
            print(p)
    return 0
