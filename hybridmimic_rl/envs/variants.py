"""The four controller variants of the paper (Sec. V (i)-(iv)) as values, not strings to compare.

=====================  ======  ==============  ======================  ====================
variant                hybrid  learned w       reference-torque cost   task suffix
=====================  ======  ==============  ======================  ====================
``beyondmimic``        no      -               -                       ``BeyondMimic``
``hybrid``             yes     yes             yes                     ``Hybrid``
``hybrid_fcs``         yes     no (reference)  yes                     ``Hybrid-FCS``
``hybrid_fcs_rtc``     yes     no (reference)  no (``K_tau = 0``)      ``Hybrid-FCS-RTC``
=====================  ======  ==============  ======================  ====================

``hybrid``: the centroidal controller adds ``u_FF`` to the PD torque (eq. 5) and the policy also
outputs ``xdot_cmd`` (and ``u_ref`` with the reference-torque cost); ``learned_contact``: the
contact state ``w`` is an action (else the fixed contact schedule, FCS, computed from the
reference motion: a foot is in contact where its reference height is below
``ControllerCfg.fcs_contact_height``, 0.007 m as in the paper's Fig. 4 caption, see
``motion.clip.contact_schedule``; not the clip's stored ``contact`` labels);
``reference_torque_cost``: the ``||u_ref + J_a F||_W`` term of eq. 11 (removed by "-RTC", and with
it the ``u_ref`` action, which acts only through that term: FCS-RTC has 23 + 6 = 29 actions).
Configs and checkpoints store the ``name``; :func:`get_variant` turns it into this value.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Variant:
    name: str
    task_suffix: str
    hybrid: bool
    learned_contact: bool
    reference_torque_cost: bool

    @property
    def fixed_contact_schedule(self) -> bool:
        """FCS: a hybrid variant whose contact state comes from the reference motion's foot height."""
        return self.hybrid and not self.learned_contact


BEYONDMIMIC = Variant("beyondmimic", "BeyondMimic", False, False, False)
HYBRID = Variant("hybrid", "Hybrid", True, True, True)
HYBRID_FCS = Variant("hybrid_fcs", "Hybrid-FCS", True, False, True)
HYBRID_FCS_RTC = Variant("hybrid_fcs_rtc", "Hybrid-FCS-RTC", True, False, False)
VARIANTS: dict[str, Variant] = {v.name: v for v in (BEYONDMIMIC, HYBRID, HYBRID_FCS, HYBRID_FCS_RTC)}


def get_variant(name: str | Variant) -> Variant:
    """The :class:`Variant` called ``name`` (a Variant is returned as it is); a clear error otherwise."""
    if isinstance(name, Variant):
        return name
    try:
        return VARIANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown variant {name!r}; variants: {list(VARIANTS)}") from None
