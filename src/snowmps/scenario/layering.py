"""How a thickness becomes layers of particles (docs/scenarios.md, "The snow as defined and as
laid").

Particles sit on a lattice of spacing l0, one particle per l0^dim of snow, so a release or a
cover ``t`` m thick is laid as layers l0 thick. Whole layers alone get the mass wrong by up to
half a layer: the paper's field set, a 0.25 m cover at l0 = 0.5 m (Saito et al. 2012, the
calculation parameters of the field cases), would be one layer of twice the cover's mass.

* **A cover keeps its mass** (``[cover] partial_layer = "sparse"``, the default): floor(t/l0)
  full layers and, for the remaining fraction f of a layer, one more layer in which a fraction f
  of the lattice sites hold a particle. The sites are chosen by ordered dithering (a Bayer
  matrix over the whole lattice), so that they are spread evenly at every scale: f = 1/2 is a
  checkerboard. The erodible cover is snow waiting to be entrained (Eq. 23), so the mass it
  can add to the flow is what must be right; where a site is empty the flow meets the bed
  beneath. ``"round"`` lays whole layers, half a layer rounding up, at least one (what a
  lattice of the paper's spacing gives; the particles' mass is then reported beside the
  cover's).
* **A release keeps its mass and its body**: a block cannot leave sites out without falling
  apart into single particles, so a release thinner than one layer by more than
  ``MASS_TOLERANCE`` is refused, naming the spacing that would lay it
  (``below_one_layer = "refuse"``, the default); ``"one-layer"`` accepts one layer and the
  larger mass it weighs. Thicker releases are laid in whole layers (their mass, within a
  third of a layer, is reported and warned about by ``snowmps check``).
"""

from __future__ import annotations

import numpy as np

from .errors import ScenarioError

MASS_TOLERANCE = 0.1  # a layer may weigh this much more than the snow it stands for
_BITS = 16  # lattice indices below 2^16 per axis: 65,536 l0, far more than any case holds


def cover_layers(thickness: float, l0: float, partial: str) -> tuple[int, float]:
    """(full layers, fraction of the next layer's sites that hold a particle) for a cover
    ``thickness`` m thick at spacing ``l0`` (see the module's docstring for ``partial``)."""
    ratio = thickness / l0
    if partial == "round":
        full = int(np.floor(ratio + 0.5))
        if full < 1:
            raise ScenarioError(f"cover.thickness_m = {thickness:g} m is less than half a "
                                f"particle spacing (spacing_m = {l0:g} m) and partial_layer "
                                "= \"round\" lays whole layers; use partial_layer = "
                                "\"sparse\" or a spacing_m of at most twice the thickness")
        return full, 0.0
    full = int(np.floor(ratio + 1e-9))
    fraction = ratio - full
    return full, (fraction if fraction > 1e-9 else 0.0)


def laid_thickness(thickness: float, l0: float, partial: str) -> float:
    """The cover's mean thickness as its particles lay it (m)."""
    full, fraction = cover_layers(thickness, l0, partial)
    return (full + fraction) * l0


def check_release_thickness(thickness: float, l0: float, what: str, policy: str) -> None:
    """A ScenarioError where a release ``thickness`` m thick would be one layer of l0 weighing
    more than (1 + MASS_TOLERANCE) times the release, unless ``policy`` is "one-layer"."""
    if policy == "one-layer" or l0 <= (1.0 + MASS_TOLERANCE) * thickness:
        return
    raise ScenarioError(f"{what}: {thickness:g} m thick, less than one particle layer at "
                        f"spacing_m = {l0:g} m, which would weigh {l0 / thickness:.2f} times "
                        f"the release; use spacing_m <= {thickness:g} (or below_one_layer = "
                        "\"one-layer\" to accept the heavier release)")


def dither_rank(i, j=None) -> np.ndarray:
    """The ordered-dithering threshold of lattice sites (i, j) (non-negative integers; j None:
    a line of sites): the Bayer matrix of 2^16 x 2^16 sites, whose lowest ranks are spread
    evenly at every scale (Bayer 1973). On a line: the van der Corput sequence (bit
    reversal)."""
    i = np.asarray(i, np.int64)
    rank = np.zeros(i.shape, np.int64)
    if j is None:
        for b in range(_BITS):  # bit b of i becomes bit (BITS - 1 - b) of the rank
            rank |= ((i >> b) & 1) << (_BITS - 1 - b)
        return rank
    j = np.asarray(j, np.int64)
    for b in range(_BITS):  # the 2x2 matrix [[0, 2], [3, 1]] at each scale, finest first
        digit = 2 * (((i >> b) ^ (j >> b)) & 1) + ((j >> b) & 1)
        rank |= digit << (2 * (_BITS - 1 - b))
    return rank


def evenly_spread(fraction: float, i, j=None) -> np.ndarray:
    """Mask holding round(fraction x n) of the n lattice sites (i, j), spread evenly
    (:func:`dither_rank`); negative indices are shifted so that the smallest is 0."""
    i = np.asarray(i, np.int64)
    rank = dither_rank(i - i.min(initial=0),
                       None if j is None else np.asarray(j, np.int64)
                       - np.asarray(j, np.int64).min(initial=0))
    keep = np.zeros(len(i), bool)
    keep[np.argsort(rank, kind="stable")[:int(round(fraction * len(i)))]] = True
    return keep
