"""Bodies of /v1/anatomy: a patient's tooth mesh in, its anatomy record out."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field
from solver.api import MolarAnatomy, Pdl

Vector = list[float]
UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "um": 1e-3, "in": 25.4}


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _three(name: str, v: Vector | None) -> None:
    if v is not None and len(v) != 3:
        raise PydanticCustomError("three_numbers", f"{name} must be three numbers (x, y, z)")


class ToothAxes(_Body):
    """The tooth's own axes in the mesh's coordinates (directions need not be unit)."""

    crown_centre_mm: Vector = Field(description="Crown centre (mesh units).")
    mesial: Vector = Field(description="Mesial direction.")
    buccal: Vector = Field(description="Buccal direction.")
    occlusal: Vector = Field(description="Occlusal direction (the long axis, crown up).")

    @model_validator(mode="after")
    def _threes(self) -> ToothAxes:
        for name in ("crown_centre_mm", "mesial", "buccal", "occlusal"):
            _three(f"axes.{name}", getattr(self, name))
        return self


class Cervical(_Body):
    """The cervical line: a plane (point and normal, mesh units) or a depth below the most
    occlusal point along the long axis (mm). Nothing: 7.5 mm below it."""

    point_mm: Vector | None = Field(None, description="A point of the cervical plane.")
    normal: Vector | None = Field(None, description="The plane's normal (turned crown-side).")
    depth_below_cusp_mm: float | None = Field(
        None, gt=0.5, le=20.0, description="Cusp tip to cervical line along the long axis, mm."
    )

    @model_validator(mode="after")
    def _one_way(self) -> Cervical:
        _three("cervical.point_mm", self.point_mm)
        _three("cervical.normal", self.normal)
        plane = self.point_mm is not None
        if plane == (self.depth_below_cusp_mm is not None):
            raise PydanticCustomError(
                "plane_or_depth",
                "cervical: give point_mm (and normal) or depth_below_cusp_mm, one of the two",
            )
        if self.normal is not None and not plane:
            raise PydanticCustomError("plane_or_depth", "cervical.normal needs point_mm")
        return self


class MeshData(_Body):
    """A triangle mesh as JSON: vertices (mesh units) and faces (0-based vertex indices,
    counter-clockwise seen from outside)."""

    vertices: list[Vector] = Field(min_length=4, description="Vertex coordinates.")
    faces: list[list[int]] = Field(min_length=4, description="Triangles: three vertex indices.")


class AnatomyOptions(_Body):
    """Everything about the tooth except the mesh file (multipart: the ``options`` part)."""

    tooth: int = Field(description="Tooth number in `numbering` (36: FDI lower left first molar).")
    numbering: Literal["fdi", "universal"] = Field("fdi", description="Tooth numbering system.")
    units: Literal["mm", "cm", "m", "um", "in"] = Field("mm", description="The mesh's units.")
    axes: ToothAxes | None = Field(None, description="The tooth's axes; else from axes_file.")
    axes_file: dict[str, Any] | None = Field(
        None,
        description="Planning software's axes (Open-Full-Jaw teeth_axes_*.json shape: "
        "Universal number -> {c, x, y, z} crown centre and axis end points, x distal, "
        "y buccal, z occlusal); neither: estimated from the shape.",
    )
    cervical: Cervical | None = Field(None, description="The cervical line.")
    occlusal_normal: Vector | None = Field(
        None, description="Occlusal-plane normal (mesh coordinates) for the crown inclination."
    )
    pdl: Pdl = Field(
        default_factory=Pdl, description="Film of the record's 6x6 (cases use theirs)."
    )

    @model_validator(mode="after")
    def _normal(self) -> AnatomyOptions:
        _three("occlusal_normal", self.occlusal_normal)
        return self


class AnatomyRequest(AnatomyOptions):
    """The JSON form of POST /v1/anatomy: the options and the mesh."""

    mesh: MeshData = Field(description="The closed tooth surface, crown and roots.")


class ToothNumber(BaseModel):
    fdi: int
    universal: int


class AxesUsed(BaseModel):
    source: Literal["given", "axes_file", "estimated"]
    crown_centre_mm: Vector
    mesial: Vector
    buccal: Vector
    occlusal: Vector
    mirrored: bool = Field(description="Mirrored into the model's right-handed frame.")


class CervicalPlane(BaseModel):
    point_mm: Vector
    normal: Vector
    axis_point_mm: Vector = Field(description="Where the long axis meets it: the tooth origin.")


class AnatomyRecord(BaseModel):
    """A stored anatomy: lengths in mm, the mesh's coordinates scaled to mm."""

    id: str | None = Field(description="Null when not stored (store=false).")
    created_at: str
    units: str
    source_format: str = Field(description="stl, ply, obj or json.")
    tooth: ToothNumber
    mesh_sha256: str = Field(description="SHA-256 of the geometry (any format, any order).")
    faces: int
    longest_extent_mm: float
    volume_mm3: float
    root_faces: int
    root_surface_area_mm2: float
    root_length_mm: float = Field(description="Cervical plane to apex along the long axis.")
    crown_height_mm: float = Field(description="Cusp tip to cervical plane along the axis.")
    axes: AxesUsed
    cervical_plane: CervicalPlane
    film_normal_stiffness_N_per_mm3: float
    film_shear_stiffness_N_per_mm3: float
    centre_of_resistance_mm: Vector = Field(description="In the mesh's coordinates (mm).")
    centre_of_resistance_tooth_mm: Vector = Field(
        description="In the tooth frame (x mesial, y buccal, z occlusal) from the origin."
    )
    cr_depth_below_cervical_line_mm: float
    stiffness_about_cr: list[list[float]] = Field(description="6x6 in the tooth frame.")
    mesial_translational_stiffness_N_per_mm: float
    crown_inclination_deg: float | None = Field(
        description="Buccolingual, from the occlusal-plane normal; negative crown-lingual."
    )
    occlusal_normal: Vector | None
    occlusal_normal_source: str | None
    case_anatomy: MolarAnatomy = Field(description="Put in a case as molar.anatomy.")
    preview_tooth_mm: list[Vector] = Field(description="Face centroids for a figure.")
    caveats: list[Caveat] = caveats_field()

    model_config = ANSWER_CONFIG


ANATOMY_EXAMPLES = {
    "tetrahedron_too_small": {
        "summary": "A JSON mesh (this one is too small to be a tooth: 422 plausible_size)",
        "value": {
            "tooth": 36,
            "mesh": {
                "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                "faces": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
            },
        },
    }
}
