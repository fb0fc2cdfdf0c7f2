"""The IR manifest's JSON document as pydantic models: what each key may hold, before any meaning.

Numbers are finite float64 (a bool is not a number, a 400-digit integer does not fit), integers
strict, labels short printable text; an edge is a union on ``kind``; the top level is closed
(``extra="forbid"``: a misspelt "deployment" must not silently fall back to a default) and the inner
objects ignore keys they do not know. ``Manifest`` is the current format (every kept edge has its
``tail``, the input ``domain`` may be stated), ``LegacyManifest`` formats 1 and 2 (no tails, a
``domain`` key ignored). ``manifest`` builds the IR's dataclasses from a validated document and
``manifest.validate`` checks what types cannot (shapes against widths, the float32 range, knots, the
expression grammar). ``described`` words pydantic's first error as one line naming the key
(``layers[0].edges[3].coef must hold numbers, got str``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import AfterValidator, AllowInfNan, BaseModel, ConfigDict, Field, Strict, ValidationError

from ..model.limits import MAX_EDGES

FORMAT = "travkan-ir/3"
READABLE_FORMATS = ("travkan-ir/1", "travkan-ir/2", FORMAT)
MAX_WIDTH = 4096
MAX_LAYERS = 8
MAX_LABEL = 200
KINDS = ("spline", "symbolic", "ppoly", "pruned")


def _printable(text: str) -> str:
    if not text.isprintable():
        raise ValueError("not printable")
    return text


Num = Annotated[float, Strict(), AllowInfNan(False)]
Int = Annotated[int, Strict()]
Label = Annotated[str, Strict(), Field(max_length=MAX_LABEL), AfterValidator(_printable)]
Text = Annotated[str, Strict()]


class _Edge(BaseModel):
    i: Int
    j: Int


class SplineEdgeDoc(_Edge):
    kind: Literal["spline"]
    coef: list[Num]
    scale_base: Num
    scale_sp: Num


class SymbolicEdgeDoc(_Edge):
    kind: Literal["symbolic"]
    family: Text
    expr: Text
    params: dict[Label, Num]
    domain: list[Num]
    fit_error: dict[Label, Num] = {}


class PPolyEdgeDoc(_Edge):
    kind: Literal["ppoly"]
    breaks: list[Num]
    coef: list[list[Num]]


class PrunedEdgeDoc(_Edge):
    kind: Literal["pruned"]
    reason: Label = ""
    contribution: Num = 0.0


class SymbolicTailDoc(SymbolicEdgeDoc):
    tail: Num  # the SiLU asymptote's scale beyond the domain (format 3)


class PPolyTailDoc(PPolyEdgeDoc):
    tail: Num


EdgeDoc = Annotated[Union[SplineEdgeDoc, SymbolicTailDoc, PPolyTailDoc, PrunedEdgeDoc], Field(discriminator="kind")]
LegacyEdgeDoc = Annotated[Union[SplineEdgeDoc, SymbolicEdgeDoc, PPolyEdgeDoc, PrunedEdgeDoc],
                          Field(discriminator="kind")]


class LayerDoc(BaseModel):
    in_dim: Int
    out_dim: Int
    grids: list[list[Num]]
    bias: list[Num]
    edges: list[EdgeDoc]


class LegacyLayerDoc(LayerDoc):
    edges: list[LegacyEdgeDoc]


class ModelDoc(BaseModel):
    feature_names: Annotated[list[Any], Field(max_length=MAX_WIDTH)]  # each by the names rule, in ``validate``
    widths: Annotated[list[Int], Field(max_length=MAX_LAYERS + 1)]
    sha256: Any  # its text is checked by ``validate`` (64 hex digits)
    k: Int


class NormalizationDoc(BaseModel):
    mean: list[Num]
    std: list[Num]
    clip: Num


class DeploymentDoc(BaseModel):
    threshold: Num = 0.0
    intensity_scales: dict[str, Num] = {}


class DomainDoc(BaseModel):
    lo: list[Num]
    hi: list[Num]
    margin: Num


class Manifest(BaseModel):
    """The whole document (format 3); fields in the order their problems are reported."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["travkan-ir/3"]
    output: Any = None  # "logits" or "margin" (required from format 2 on)
    model: ModelDoc
    normalization: NormalizationDoc
    layers: Annotated[list[LayerDoc], Field(max_length=MAX_LAYERS)]
    generator: dict[Label, Label] = {}
    report: dict[str, Any] = {}
    deployment: DeploymentDoc = DeploymentDoc()
    domain: DomainDoc = None  # type: ignore[assignment]  # absent: no cell is ever out of the domain; null is refused
    form: Any  # one of FORMS, in ``validate``


class LegacyManifest(Manifest):
    """Formats 1 and 2: edges without tails; a ``domain`` key is not read."""

    format: Literal["travkan-ir/1", "travkan-ir/2"]
    layers: Annotated[list[LegacyLayerDoc], Field(max_length=MAX_LAYERS)]
    domain: Any = None


TOP_LEVEL_KEYS = ("format", "form", "output", "generator", "model", "normalization", "layers", "report", "deployment",
                  "domain")
_LISTS = {("layers",): f"a list of at most {MAX_LAYERS} layers", ("model", "feature_names"):
          f"a list of at most {MAX_WIDTH} names", ("model", "widths"): f"a list of at most {MAX_LAYERS + 1} numbers"}


def document(data: Any) -> Manifest:
    """The validated document of the format it declares (``ValidationError`` or ``ValueError`` otherwise)."""
    if not isinstance(data, dict):
        raise ValueError("top level must be an object")
    unknown = sorted(str(k) for k in data if k not in TOP_LEVEL_KEYS)
    if unknown:  # a misspelt key (say "deploymnet") must not silently fall back to a default
        key = unknown[0]
        if len(key) > MAX_LABEL or not key.isprintable():
            raise ValueError(f"key must be printable text of at most {MAX_LABEL} characters")
        raise ValueError(f"unknown top-level key {key!r} (known: {', '.join(TOP_LEVEL_KEYS)})")
    if data.get("format") not in READABLE_FORMATS:
        raise ValueError(f"format must be one of {READABLE_FORMATS}, got {data.get('format')!r}")
    if data["format"] != READABLE_FORMATS[0] and "output" not in data:
        raise ValueError("missing key 'output'")
    if too_many_edges(data):
        raise ValueError(f"more than {MAX_EDGES} edges in all")
    return (Manifest if data["format"] == FORMAT else LegacyManifest).model_validate(data)


def too_many_edges(data: Any) -> bool:
    """More than MAX_EDGES edges in all, counted before any edge is read (a small file can list many)."""
    layers = data.get("layers") if isinstance(data, dict) else None
    if not isinstance(layers, list) or len(layers) > MAX_LAYERS:
        return False
    return sum(len(ld["edges"]) for ld in layers if isinstance(ld, dict) and isinstance(ld.get("edges"), list)) > MAX_EDGES


def _path(loc: tuple) -> tuple:
    """The error's location without the union tag pydantic inserts after an edge's index."""
    out: list = []
    for n, part in enumerate(loc):
        if part in KINDS and n >= 2 and loc[n - 2] == "edges" and isinstance(loc[n - 1], int):
            continue
        out.append(part)
    return tuple(out)


def _where(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def described(exc: ValidationError) -> str:
    """The first error as the manifest's reader words it."""
    errors = exc.errors(include_url=False)
    err = errors[0]
    kind, value, path = err["type"], err["input"], _path(err["loc"])
    if path and path[-1] == "[key]":
        return f"{_where(path[:-2]) or 'top level'} key must be printable text of at most {MAX_LABEL} characters"
    where = _where(path)
    if kind == "missing":
        return f"missing key {path[-1]!r}"
    if kind == "union_tag_not_found":
        return "missing key 'kind'"
    if kind == "union_tag_invalid":
        return f"{where}.kind {err['ctx']['tag']!r} is not spline, symbolic, ppoly or pruned"
    if path in _LISTS or path[:-1] in _LISTS and isinstance(path[-1], int) and kind != "int_type":
        return f"{_where(path if path in _LISTS else path[:-1])} must be {_LISTS.get(path) or _LISTS[path[:-1]]}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"{where} must be an object"
    if kind in ("list_type", "too_long", "too_short"):
        if path[-1] == "coef" and "ppoly" in err["loc"]:
            return f"{where} must be a list of pieces"
        return f"{where} must be a list of numbers" if path[-1] != "edges" else f"{where} must be a list of edges"
    if path[-1] in ("family", "expr"):
        return f"{_where(path[:-1])}: expr and family must be strings"
    if kind in ("string_type", "string_too_long", "value_error"):
        return f"{where} must be printable text of at most {MAX_LABEL} characters"
    if kind == "int_type":
        return f"{_where(_number(path))} must be an integer"
    if kind == "finite_number":
        return f"{_where(_number(path))} must be finite"
    if kind == "float_type" and isinstance(value, int) and not isinstance(value, bool):
        return f"{_where(_number(path))}: {str(value)[:20]}... does not fit a float64"
    return f"{_where(_number(path))} must hold numbers, got {type(value).__name__}"


def _number(path: tuple) -> tuple:
    """A number's place as its list (``bias``, ``coef[3]``): the reader names lists, not their entries."""
    return path[:-1] if path and isinstance(path[-1], int) else path
