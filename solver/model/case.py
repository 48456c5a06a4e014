"""The case: every input of every computation, with the paper's case as defaults.

Frame and signs as MODEL.md section 1: x mesial, y buccal, z occlusal, origin at the
molar bracket slot centre before movement. Lengths in mm unless the name says
otherwise (the wire and slot sizes are in inches, as orthodontists quote them).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from solver.model.section import MM_PER_IN, Section
from solver.model.stiffness_check import check_user_stiffness


class _Strict(BaseModel):
    """Base: unknown fields rejected, NaN and infinity rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


def _field(default: Any, description: str, **rules: Any) -> Any:
    """A field whose default is also its schema example; ``rules``: pydantic's constraints
    (``gt``, ``ge``, ``lt``, ``le`` in the field's own unit, ``pattern``)."""
    return Field(default, description=description, examples=[default], **rules)


class Wire(_Strict):
    """Rectangular stainless-steel archwire."""

    height_in: float = _field(
        0.018, "Wire height along z (occlusogingival), inches.", gt=0.005, le=0.03
    )
    width_in: float = _field(0.025, "Wire width along y (buccolingual), inches.", gt=0.005, le=0.03)
    youngs_modulus_GPa: float = _field(200.0, "Young's modulus of the wire, GPa.", gt=1.0, le=500.0)
    poisson_ratio: float = _field(0.3, "Poisson's ratio of the wire.", ge=0.0, lt=0.5)
    torsion_constant: Literal["paper", "saint_venant"] = _field(
        "paper",
        "Torsion constant J: 'paper' = 0.181 w b^3 (equation 5), "
        "'saint_venant' = beta b w^3 (about 1.8 times softer in twist).",
    )


class Loop(_Strict):
    """The running loop: one helical turn in the vertical (xz) plane, hanging gingivally."""

    diameter_mm: float = _field(
        3.0, "Loop diameter D, mm; 0 means a plain wire without a loop.", ge=0.0, le=10.0
    )
    distance_from_molar_bracket_mm: float = _field(
        10.5,
        "Loop position a, centre to centre: from the molar bracket centre to the "
        "loop centre, mm. The bracket can travel a - D/2 - W/2 before it meets the loop.",
        gt=0.0,
        le=40.0,
    )
    helix_offset_mm: float = _field(
        0.0,
        "Buccolingual offset of the loop's two legs, mm: the turn is a helix and the "
        "mesial leg (with the premolar bracket) lies this far lingual of the distal leg "
        "(negative: buccal). 0 = a planar turn (the paper's beam model); one wire width "
        "(0.635 mm for 0.025 in) for a helix wound from a straight wire.",
        ge=-2.0,
        le=2.0,
    )
    inclination_deg: float = _field(
        0.0,
        "Inclination kappa of the loop plane about the wire's axis (+x, mesial) at "
        "the loop, deg, right-handed: negative turns the apex lingually (kappa = -15 puts the "
        "apex D sin 15 deg = 0.78 mm lingual of the legs for D = 3 mm), positive buccally. The "
        "section turns with the loop and the tip-back / toe-in kinks act about the loop's own "
        "axes (its normal and its in-plane vertical), as the FE applies its moment pairs at "
        "the apex. 0 = the loop in the vertical xz plane (the paper's beam model).",
        ge=-60.0,
        le=60.0,
    )


class Brackets(_Strict):
    """Premolar clamp and molar bracket."""

    interbracket_distance_mm: float = _field(
        16.1,
        "Distance from the molar bracket centre to the premolar bracket (the wire's "
        "clamp), mm; the beam-theory estimate uses it as C.",
        gt=1.0,
        le=50.0,
    )
    molar_bracket_width_mm: float = _field(
        4.0, "Mesiodistal width W of the molar bracket, mm.", gt=0.5, le=10.0
    )
    slot_height_in: float = _field(0.022, "Slot height (along z), inches.", gt=0.005, le=0.04)
    slot_depth_in: float = _field(0.028, "Slot depth (along y), inches.", gt=0.005, le=0.04)


class Mechanics(_Strict):
    """Loads and the bend model."""

    protraction_force_N: float = _field(
        2.0, "Protraction force P on the molar bracket towards the premolar, N.", gt=0.0, le=10.0
    )
    friction_coefficient: float = _field(0.15, "Wire-slot friction coefficient mu.", ge=0.0, le=1.0)
    bend_element_length_mm: float = _field(
        1.0,
        "Element length h that converts a bend moment pair m into an angle "
        "m h / (E I), mm; sets both planes unless the per-plane lengths below are given.",
        gt=0.01,
        le=10.0,
    )
    bent_rest_shape: bool = _field(
        False,
        "Compute the wire's flexibility on the bent centerline (the half turn and "
        "the distal leg turned by the bends) instead of the straight one.",
    )
    bend_element_length_tip_mm: float | None = _field(
        None,
        "Element length h of the tip-back moment pair m1 (in-plane, E Iy), mm; "
        "default bend_element_length_mm.",
        gt=0.01,
        le=10.0,
    )
    bend_element_length_toe_mm: float | None = _field(
        None,
        "Element length h of the toe-in moment pair m2 (out-of-plane, E Iz), mm; "
        "default bend_element_length_mm.",
        gt=0.01,
        le=10.0,
    )

    def h_tip_mm(self) -> float:
        """Element length of the tip-back moment pair, mm (per-plane value or the common one)."""
        h = self.bend_element_length_tip_mm
        return self.bend_element_length_mm if h is None else h

    def h_toe_mm(self) -> float:
        """Element length of the toe-in moment pair, mm (per-plane value or the common one)."""
        h = self.bend_element_length_toe_mm
        return self.bend_element_length_mm if h is None else h


class Pdl(_Strict):
    """Periodontal ligament film."""

    youngs_modulus_MPa: float = _field(0.13, "PDL Young's modulus, MPa.", ge=0.01, le=100.0)
    poisson_ratio: float = _field(0.45, "PDL Poisson's ratio (below 0.5).", ge=0.0, lt=0.5)
    thickness_mm: float = _field(0.2, "PDL film thickness, mm.", gt=0.01, le=2.0)


class Root(_Strict):
    """Idealised two-rooted mandibular first molar root (trunk and two elliptic paraboloids)."""

    mesiodistal_width_mm: float = _field(
        9.0, "Mesiodistal width of the root at the cervical line, mm.", gt=2.0, le=16.0
    )
    buccolingual_width_mm: float = _field(
        8.5, "Buccolingual width of the trunk and each root, mm.", gt=2.0, le=16.0
    )
    trunk_length_mm: float = _field(
        3.0, "Cervical line to furcation (root trunk height), mm.", gt=0.2, le=10.0
    )
    root_length_mm: float = _field(
        13.5, "Cervical line to apex, trunk included, mm.", gt=3.0, le=30.0
    )
    root_separation_mm: float = _field(
        5.0, "Distance between the mesial and distal root axes, mm.", gt=1.0, le=16.0
    )

    @model_validator(mode="after")
    def _consistent(self) -> Root:
        if not self.trunk_length_mm < self.root_length_mm:
            raise PydanticCustomError(
                "trunk_shorter_than_root",
                f"molar.root.trunk_length_mm ({self.trunk_length_mm}) must be shorter than "
                f"molar.root.root_length_mm ({self.root_length_mm})",
            )
        sep, width = self.root_separation_mm, self.mesiodistal_width_mm
        if not (width / 2.0 <= sep < width):
            raise PydanticCustomError(
                "roots_fit_trunk",
                f"molar.root.root_separation_mm ({sep}) must lie between half of and the whole "
                f"molar.root.mesiodistal_width_mm ({width}): two separate roots inside the trunk",
            )
        return self


class BendBounds(_Strict):
    """Bounds on the bends, degrees."""

    tip_back_min_deg: float = Field(0.0, ge=-45, le=45, description="Least tip-back, deg.")
    tip_back_max_deg: float = Field(30.0, ge=-45, le=45, description="Most tip-back, deg.")
    toe_in_min_deg: float = Field(0.0, ge=-45, le=45, description="Least toe-in, deg.")
    toe_in_max_deg: float = Field(30.0, ge=-45, le=45, description="Most toe-in, deg.")

    @model_validator(mode="after")
    def _ordered(self) -> BendBounds:
        for name in ("tip_back", "toe_in"):
            lo, hi = getattr(self, f"{name}_min_deg"), getattr(self, f"{name}_max_deg")
            if not lo <= hi:
                raise PydanticCustomError(
                    "min_not_above_max",
                    f"bounds.{name}_min_deg ({lo}) must not exceed bounds.{name}_max_deg ({hi})",
                )
        return self


ANATOMY_ID_PATTERN = r"^an_[0-9a-f]{24}$"


class MolarAnatomy(_Strict):
    """A patient's own root (POST /v1/anatomy's ``case_anatomy``): the film law's geometry
    integrated over the root's triangles, in the tooth frame (x mesial, y buccal, z occlusal)
    about the point where the long axis meets the cervical plane. The case's ``molar.pdl``
    film multiplies it, ``K = kn * normal_matrix + ks * shear_matrix``, and the root is placed
    (as the default one) with its centre of resistance on the case's ``r_CR``."""

    mesh_sha256: str = Field(
        pattern=r"^[0-9a-f]{64}$",
        description="SHA-256 of the tooth's geometry (POST /v1/anatomy's mesh_sha256).",
    )
    normal_matrix: list[list[float]] = Field(
        description="Kn = integral G^T n n^T G dA over the root, 6x6 (mm^2, mm^3, mm^4)."
    )
    shear_matrix: list[list[float]] = Field(
        description="Ks = integral G^T (I - n n^T) G dA over the root, 6x6 (mm^2, mm^3, mm^4)."
    )

    @model_validator(mode="after")
    def _geometry(self) -> MolarAnatomy:
        for name in ("normal_matrix", "shear_matrix"):
            rows = getattr(self, name)
            if len(rows) != 6 or any(len(r) != 6 for r in rows):
                raise PydanticCustomError("six_by_six", f"molar.anatomy.{name} must be 6x6")
        total = [
            [a + b for a, b in zip(ra, rb, strict=True)]
            for ra, rb in zip(self.normal_matrix, self.shear_matrix, strict=True)
        ]
        try:
            check_user_stiffness(total)
        except ValueError as exc:
            raise PydanticCustomError(
                "symmetric_positive_definite_6x6", f"molar.anatomy (normal + shear): {exc}"
            ) from None
        return self


class Molar(_Strict):
    """The molar: centre of resistance, PDL and (optionally) a caller's own stiffness."""

    cr_apical_mm: float = _field(
        7.3,
        "Centre of resistance, apical of the bracket slot centre, mm (tipping arm).",
        gt=0.5,
        le=20.0,
    )
    cr_lingual_mm: float = _field(
        5.3,
        "Centre of resistance, lingual of the bracket slot centre, mm (rotation arm).",
        gt=0.0,
        le=15.0,
    )
    pdl: Pdl = Field(default_factory=Pdl, description="PDL film properties.")
    root: Root = Field(default_factory=Root, description="Root geometry of the default PDL model.")
    substructure_stiffness: list[list[float]] | None = _field(
        None,
        "Optional 6x6 tooth stiffness about the bracket slot centre (the paper's "
        "substructure element), (ux,uy,uz,rx,ry,rz) to (Fx,Fy,Fz,Mx,My,Mz) in N/mm, N/rad, "
        "N mm/mm and N mm/rad; symmetric positive definite. Replaces the PDL film model.",
    )
    anatomy_id: str | None = _field(
        None,
        "A stored anatomy (POST /v1/anatomy) of this client: the patient's own "
        "root replaces molar.root. The service fills molar.anatomy from it (and records its "
        "mesh_sha256 with a plan).",
        pattern=ANATOMY_ID_PATTERN,
    )
    anatomy: MolarAnatomy | None = _field(
        None,
        "The patient's own root inline (an anatomy record's case_anatomy), for "
        "one-off calls; replaces molar.root. Filled in by the service from molar.anatomy_id.",
    )
    pdl_turns_with_tooth: bool = _field(
        False,
        "Turn the tooth's 6x6 PDL stiffness with its accumulated rotation at every "
        "step (K = T K0 T^T, T the small rotation) instead of keeping it in the initial axes.",
    )
    crown_inclination_deg: float = _field(
        0.0,
        "Buccolingual inclination of the molar's long axis from the occlusal-plane "
        "normal (+z), deg: negative crown-lingual, positive crown-buccal (a turn of -this "
        "about +x, mesial). Mandibular first molars are typically about -20 deg "
        "(crown-lingual). Its effects are switched by crown_turns_slot and "
        "crown_sets_tooth_frame; 0 = the long axis on the occlusal-plane normal.",
        ge=-45.0,
        le=45.0,
    )
    crown_turns_slot: bool = _field(
        True,
        "With crown_inclination_deg: the tube's slot turned with the crown about x "
        "(the contact law's two planes and their play in the slot's own axes).",
    )
    crown_sets_tooth_frame: bool = _field(
        True,
        "With crown_inclination_deg: the answer's tooth-frame angles are read in "
        "the tooth's own axes (tip about its buccolingual axis, rotation about its long axis); "
        "false: the tooth frame is the occlusal-plane frame.",
    )

    @field_validator("substructure_stiffness")
    @classmethod
    def _six_by_six(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is None:
            return value
        try:
            check_user_stiffness(value)
        except ValueError as exc:
            raise PydanticCustomError("symmetric_positive_definite_6x6", str(exc)) from None
        return value

    @model_validator(mode="after")
    def _one_tooth_model(self) -> Molar:
        if self.substructure_stiffness is not None and (
            self.anatomy is not None or self.anatomy_id is not None
        ):
            raise PydanticCustomError(
                "one_tooth_model",
                "molar.substructure_stiffness and molar.anatomy / molar.anatomy_id exclude "
                "each other: give the tooth's stiffness or its root, not both",
            )
        return self


class AnchorageTooth(_Strict):
    """One tooth of the anchorage unit: a single root (a circular paraboloid)."""

    name: str = Field(
        description="Label, e.g. 'P1' (first premolar).", max_length=16, examples=["P1"]
    )
    root_surface_area_mm2: float = Field(
        gt=10.0, le=1000.0, description="Root surface area carrying PDL, mm^2.", examples=[180.0]
    )
    root_length_mm: float = Field(
        gt=3.0, le=30.0, description="Cervical line to apex, mm.", examples=[14.0]
    )
    crown_length_mm: float = Field(
        gt=3.0,
        le=20.0,
        description="Crown length (the bracket sits at mid-crown), mm.",
        examples=[8.5],
    )
    crown_width_mm: float = Field(
        gt=2.0,
        le=15.0,
        description="Mesiodistal crown width (spacing along the wire), mm.",
        examples=[7.0],
    )


def _default_anchorage_teeth() -> list[AnchorageTooth]:
    """Mandibular P1, C, I2, I1: root surface areas after Jepsen (Acta Odontol Scand 1963;
    21:35-46), lengths and crown widths after Wheeler's Dental Anatomy (solver.model.anchorage)."""
    rows = (
        ("P1", 180.0, 14.0, 8.5, 7.0),
        ("C", 268.0, 16.0, 11.0, 7.0),
        ("I2", 168.0, 14.0, 9.5, 5.5),
        ("I1", 154.0, 12.5, 9.0, 5.0),
    )
    return [
        AnchorageTooth(
            name=n, root_surface_area_mm2=a, root_length_mm=r, crown_length_mm=c, crown_width_mm=w
        )
        for n, a, r, c, w in rows
    ]


class Anchorage(_Strict):
    """The teeth the wire is clamped to (MODEL.md 5.2)."""

    mode: Literal["fixed", "reciprocal"] = _field(
        "fixed",
        "'fixed': the wire is clamped at an immovable premolar bracket (the beam "
        "theory's assumption). 'reciprocal': the first premolar and the anterior teeth of the "
        "modelled side form one unit on their own PDL that carries the clamp and moves by the "
        "same step rule under the reactions (sagittal motion only: the midline symmetry holds "
        "its buccolingual translation and its rotations about x and z).",
    )
    teeth: list[AnchorageTooth] = Field(
        default_factory=_default_anchorage_teeth,
        min_length=1,
        max_length=8,
        description="The unit's teeth from the premolar towards the midline (used when mode is "
        "'reciprocal'); the PDL film is molar.pdl's.",
    )
    spread: float = _field(
        1.0,
        "Scale of the teeth's spacing along the wire (1: unrolled arch, each tooth "
        "half the sum of neighbouring crown widths from the last; 0: every root under the "
        "premolar bracket).",
        ge=0.0,
        le=1.0,
    )


class Case(_Strict):
    """One protraction case. ``{}`` is the paper's case."""

    wire: Wire = Field(default_factory=Wire, description="The archwire.")
    loop: Loop = Field(default_factory=Loop, description="The running loop.")
    brackets: Brackets = Field(default_factory=Brackets, description="Brackets and slot.")
    mechanics: Mechanics = Field(default_factory=Mechanics, description="Loads and bend model.")
    molar: Molar = Field(default_factory=Molar, description="The molar and its PDL.")
    anchorage: Anchorage = Field(
        default_factory=Anchorage, description="The anchorage teeth that carry the wire's clamp."
    )
    steps: int = _field(
        1500,
        "Number of remodelling steps N (the paper's 1500 closes its space). The "
        "service takes at most LOOPBEND_MAX_STEPS (the maximum its schema shows).",
        ge=1,
    )

    @model_validator(mode="after")
    def _cross_field_rules(self) -> Case:
        w, b = self.wire, self.brackets
        if not w.height_in < b.slot_height_in:
            raise PydanticCustomError(
                "wire_fits_slot",
                f"wire.height_in ({w.height_in}) must be smaller than brackets.slot_height_in "
                f"({b.slot_height_in}): the wire must fit the slot",
            )
        if not w.width_in < b.slot_depth_in:
            raise PydanticCustomError(
                "wire_fits_slot",
                f"wire.width_in ({w.width_in}) must be smaller than brackets.slot_depth_in "
                f"({b.slot_depth_in}): the wire must fit the slot",
            )
        a = self.loop.distance_from_molar_bracket_mm
        r = self.loop.diameter_mm / 2.0
        half_w = b.molar_bracket_width_mm / 2.0
        if not a - r > half_w:
            raise PydanticCustomError(
                "loop_clear_of_molar_bracket",
                f"loop.distance_from_molar_bracket_mm ({a}) minus half of loop.diameter_mm "
                f"({self.loop.diameter_mm}) must exceed half of brackets.molar_bracket_width_mm "
                f"({b.molar_bracket_width_mm}): the loop must lie mesial of the molar bracket",
            )
        if not a < b.interbracket_distance_mm:
            raise PydanticCustomError(
                "loop_inside_span",
                f"loop.distance_from_molar_bracket_mm ({a}) must be smaller than "
                f"brackets.interbracket_distance_mm ({b.interbracket_distance_mm}): the loop must "
                "lie between the molar bracket and the premolar clamp",
            )
        if self.loop.diameter_mm == 0.0 and self.loop.helix_offset_mm != 0.0:
            raise PydanticCustomError(
                "helix_needs_a_loop",
                f"loop.helix_offset_mm ({self.loop.helix_offset_mm}) must be 0 when "
                "loop.diameter_mm is 0: a plain wire has no helix whose legs could be offset",
            )
        if self.loop.diameter_mm == 0.0 and self.loop.inclination_deg != 0.0:
            raise PydanticCustomError(
                "inclination_needs_a_loop",
                f"loop.inclination_deg ({self.loop.inclination_deg}) must be 0 when "
                "loop.diameter_mm is 0: a plain wire has no loop plane to incline",
            )
        return self

    # Derived quantities (mm, rad) used by the solvers.
    def section(self) -> Section:
        """The wire section in mm and MPa."""
        w = self.wire
        return Section.from_inches(
            w.height_in, w.width_in, w.youngs_modulus_GPa, w.poisson_ratio, w.torsion_constant
        )

    def play_tip_rad(self) -> float:
        """Free rotation of the wire in the slot about y: (slot_height - w) / W, rad."""
        b = self.brackets
        return (b.slot_height_in - self.wire.height_in) * MM_PER_IN / b.molar_bracket_width_mm

    def play_rotation_rad(self) -> float:
        """Free rotation of the wire in the slot about z: (slot_depth - b) / W, rad."""
        b = self.brackets
        return (b.slot_depth_in - self.wire.width_in) * MM_PER_IN / b.molar_bracket_width_mm

    def travel_available_mm(self) -> float:
        """Mesial travel of the molar bracket before it meets the loop, a - D/2 - W/2, mm
        (``a`` is centre to centre: molar bracket centre to loop centre)."""
        return (
            self.loop.distance_from_molar_bracket_mm
            - 0.5 * self.loop.diameter_mm
            - 0.5 * self.brackets.molar_bracket_width_mm
        )

    def cr_position_mm(self) -> tuple[float, float, float]:
        """Centre of resistance before movement: (0, -cr_lingual, -cr_apical), mm."""
        return (0.0, -self.molar.cr_lingual_mm, -self.molar.cr_apical_mm)


DEFAULT_CASE = Case()

__all__ = [
    "Anchorage",
    "AnchorageTooth",
    "BendBounds",
    "Brackets",
    "Case",
    "DEFAULT_CASE",
    "Loop",
    "Mechanics",
    "Molar",
    "MolarAnatomy",
    "Pdl",
    "Root",
    "Wire",
]
