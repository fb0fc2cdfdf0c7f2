"""Intensity scales: what each intensity channel's full scale is, so every sensor's features share one unit.

A reader declares the full-scale value of each channel it fills (SemanticKITTI remission 1,
nuScenes intensity 255, Ouster reflectivity 255, ...); the features divide the channel by it
(channel * (1 / scale), the reciprocal taken in float64 as the generated C does), so the remission
and reflectivity statistics of every sensor are in [0, 1] units. The scale a table was built with
travels with it (table, checkpoint, manifest, generated feature extractor): two tables, or a model
and a table, at different scales are refused, because a wrong scale shifts every intensity feature.

Scales are keyed by the feature prefix of their channel (``CHANNELS``). A table or model written
before scales were recorded holds raw channel values: it reads as scale 1 for every channel.
"""

from __future__ import annotations

from typing import Mapping, Sequence

from ..errors import InputError

CHANNELS = {"rem": "remission", "refl": "reflectivity"}  # feature prefix -> Scan attribute
PARAMS = {"rem": "intensity_scale", "refl": "reflectivity_scale"}  # the parameter that overrides each one
LEGACY_SCALE = 1.0

Scales = dict[str, float]
# A scale and its reciprocal are float32 constants in the generated C, so both must be finite there.
MIN_SCALE, MAX_SCALE = 1e-30, 1e30


def scale_ok(value: object) -> bool:
    """A number (not a bool) in [MIN_SCALE, MAX_SCALE]."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and MIN_SCALE <= value <= MAX_SCALE)


def check_scale(value: object, arg: str) -> float:
    """A full-scale value (``scale_ok``); anything else is an InputError naming ``arg``."""
    try:
        scale = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{arg} {value!r}: not a number") from None
    if not scale_ok(scale):
        raise InputError(f"{arg} {value!r}: must be a number in {MIN_SCALE:g}..{MAX_SCALE:g} "
                         "(the channel's full-scale value)")
    return scale


def channels_of(feature_names: Sequence[str]) -> list[str]:
    """The channel prefixes whose statistics appear among ``feature_names``, in CHANNELS order."""
    return [p for p in CHANNELS if any(str(n).startswith(p + "_") for n in feature_names)]


def scales_for(feature_names: Sequence[str], recorded: Mapping[str, float] | None, where: str) -> Scales:
    """The scale of every channel the features use: the recorded ones, the legacy 1 where none is recorded.

    A recorded scale for a channel the features do not use is dropped; a bad value or an unknown
    channel is an InputError naming ``where``."""
    recorded = dict(recorded or {})
    unknown = sorted(set(recorded) - set(CHANNELS))
    if unknown:
        raise InputError(f"{where}: unknown intensity channel {unknown[0]!r} (known: {', '.join(CHANNELS)})")
    out: Scales = {}
    for prefix in channels_of(feature_names):
        value = recorded.get(prefix, LEGACY_SCALE)
        if not scale_ok(value):
            raise InputError(f"{where}: intensity scale of {CHANNELS[prefix]} is {value!r}, not a number in "
                             f"{MIN_SCALE:g}..{MAX_SCALE:g}")
        out[prefix] = float(value)
    return out


def describe(scales: Mapping[str, float]) -> str:
    """'remission / 255, reflectivity / 255' (or 'no intensity channel')."""
    if not scales:
        return "no intensity channel"
    return ", ".join(f"{CHANNELS[p]} / {s:g}" for p, s in scales.items())


def check_same(expected: Mapping[str, float], got: Mapping[str, float], where: str, against: str,
               hint: str = "") -> None:
    """Refuse ``got`` (the scales of ``where``) unless it equals ``expected`` (those of ``against``)."""
    if dict(expected) != dict(got):
        raise InputError(f"{where}: built at intensity scale {describe(got)}, but {against} is at "
                         f"{describe(expected)}{hint}")


def inverse(scales: Mapping[str, float]) -> dict[str, float]:
    """The float64 reciprocal every feature path multiplies the channel by."""
    return {p: 1.0 / s for p, s in scales.items()}
