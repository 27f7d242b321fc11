"""Analysis of sheared spherocylinder runs: rheology, alignment, contacts and jamming.

This package turns the numbers a `spherocyl` run records (flow curves, particle axes, contact
counts, compression stages) into the observables of the study it reproduces (see
``MODEL.md``, sections "Observables" and "What the paper reports"). The fits depend on numpy
and scipy only and work on any data laid out the same way. The observables that the engine
itself computes (the nematic tensor, S2 and the director, the local alignment, beta_xy and its
histogram, the side/end contact ratio, the jamming density of a compression cycle) are the
engine's functions, called through the native module ``spherocyl._core``: one definition, with
one set of conventions, for the run files and for this package.

Units and conventions (those of the engine)
-------------------------------------------
* Lengths in small-particle diameters ``D_s``; stress (and pressure) in ``k_n / D_s``; time in
  ``sqrt(m / k_n)``, so a strain rate ``gd`` is in ``sqrt(k_n / m)`` and the Bagnold viscosity
  ``eta = sigma / gd**2`` is in ``m / D_s`` (``= k_n / D_s * (m / k_n)``). Volume fractions and
  angles are dimensionless (angles in degrees where stated).
* Shear flow ``v_x = gd (y - L_y/2)``: x is the flow direction, y the gradient direction, z the
  vorticity direction. The shear stress is ``sigma = -P_xy``, positive under this flow.
* Particle axes ``u`` are unit vectors along the spine (body z axis); ``u`` and ``-u`` describe
  the same particle. Every function that takes axes normalises them, so any nonzero length is
  accepted; a zero or non-finite axis is refused.
* ``beta_xy`` is in (-90, 90]; an axis along z (no projection on the xy plane) has
  ``beta_xy = 90``. Histogram bins are closed on their upper edge. The director is signed so
  that its first component larger than 1e-12 in magnitude is positive.

Contents
--------
Flow curves (:mod:`.flow_curves`): :func:`bagnold_viscosity`, :func:`eta_vs_sigma`,
:func:`fit_herschel_bulkley`, :func:`local_exponent`, :func:`thickening_onset_stress`.
Frictionless scaling collapse (:mod:`.collapse`): :func:`collapse_coordinates`,
:func:`collapse_quality`, :func:`fit_scaling_collapse`.
Alignment (:mod:`.alignment`): :func:`nematic_tensor`, :func:`s2_and_director`,
:func:`local_alignment`, :func:`beta_xy`, :func:`beta_xy_histogram`, :func:`beta_xy_peak`.
Contacts (:mod:`.contacts`): :func:`side_end_ratio`, :func:`fabric_tensor`,
:func:`normal_force_distribution` (of the contact network :meth:`spherocyl.RunFile.contacts`
reads).
Jamming (:mod:`.jamming`): :func:`jamming_density_from_compression`,
:func:`jamming_density_from_flow_curves`.
Displacements (:mod:`.displacements`): :func:`non_affine_displacements`,
:func:`mean_squared_displacement`, :func:`velocity_profile`, of the unwrapped trajectory that
:meth:`spherocyl.RunFile.trajectory` reads.
"""

from ._arrays import FloatArray, FloatOrArray
from .alignment import (
    BetaHistogram,
    NematicOrder,
    beta_xy,
    beta_xy_histogram,
    beta_xy_peak,
    local_alignment,
    nematic_tensor,
    s2_and_director,
)
from .collapse import (
    CollapseCoordinates,
    ScalingCollapseFit,
    collapse_coordinates,
    collapse_quality,
    fit_scaling_collapse,
)
from .contacts import ForceDistribution, fabric_tensor, normal_force_distribution, side_end_ratio
from .displacements import (
    MeanSquaredDisplacement,
    VelocityProfile,
    mean_squared_displacement,
    non_affine_displacements,
    velocity_profile,
)
from .flow_curves import (
    BAGNOLD_EXPONENT,
    HerschelBulkleyFit,
    LocalExponent,
    ViscosityCurve,
    bagnold_viscosity,
    eta_vs_sigma,
    fit_herschel_bulkley,
    local_exponent,
    thickening_onset_stress,
)
from .jamming import (
    FlowCurveJammingFit,
    jamming_density_from_compression,
    jamming_density_from_flow_curves,
)

__all__ = [
    "BetaHistogram",
    "CollapseCoordinates",
    "FlowCurveJammingFit",
    "ForceDistribution",
    "HerschelBulkleyFit",
    "LocalExponent",
    "MeanSquaredDisplacement",
    "NematicOrder",
    "ScalingCollapseFit",
    "VelocityProfile",
    "ViscosityCurve",
    "bagnold_viscosity",
    "beta_xy",
    "beta_xy_histogram",
    "beta_xy_peak",
    "collapse_coordinates",
    "collapse_quality",
    "eta_vs_sigma",
    "fabric_tensor",
    "fit_herschel_bulkley",
    "fit_scaling_collapse",
    "jamming_density_from_compression",
    "jamming_density_from_flow_curves",
    "local_alignment",
    "local_exponent",
    "mean_squared_displacement",
    "nematic_tensor",
    "non_affine_displacements",
    "normal_force_distribution",
    "s2_and_director",
    "side_end_ratio",
    "thickening_onset_stress",
    "velocity_profile",
]
