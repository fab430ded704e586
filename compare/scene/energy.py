"""Energy of the materials: the lobes' largest albedo, and the check that no material reflects more than it receives."""

from __future__ import annotations

import numpy as np

from ..lobes import lobe_albedo_max  # one quadrature for the lobes (compare.scene re-exports the name)
from .model import Material


def energy_problem(m: Material) -> tuple[str, str] | None:
    """What makes ``m`` reflect more than it receives, as (key, message); None if nothing does.

    With a specular lobe ρ_d + A_max(n)·ρ_s must not exceed 1 in any channel
    (A_max = :func:`lobe_albedo_max`, the largest directional albedo of the
    lobe; the key blamed is ``k_specular``); without one ρ_d must not (the key
    is ``k_diffuse``). A textured ρ is taken at its largest texel (bilinear
    filtering never exceeds it).
    """
    if m.has_specular:
        a_max = lobe_albedo_max(m.model, m.exponent)
        total = m.rho_d_max + a_max * m.rho_s_max  # the largest texel of a texture
        worst = int(np.argmax(total))
        if total[worst] > 1.0 + 1e-4:  # quadrature accuracy of lobe_albedo_max
            return "k_specular", (
                f"reflects more than it receives: ρ_d + {a_max:.4f}·ρ_s = {total[worst]:.4f} > 1 in channel "
                f"{'RGB'[worst]} (the {m.model} lobe with n = {m.exponent:g} has directional albedo up to "
                f"{a_max:.4f}·ρ_s); lower k_diffuse or k_specular"
            )
    elif (m.rho_d_max > 1.0 + 1e-12).any():
        return "k_diffuse", f"diffuse albedo {list(m.rho_d_max)} is above 1"
    return None
