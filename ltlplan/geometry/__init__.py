"""Shapes of a site and the one set of geometric functions every stage calls (see
:mod:`ltlplan.geometry.shapes`)."""

from ltlplan.geometry.shapes import (
    OBS,
    Disc,
    Obstacle,
    Polygon,
    Rect,
    Region,
    corridor,
    deepest_point,
    label_matrix,
    label_sets_sparse,
    labels_at,
    line_length,
    point_segment_distance,
    segment_samples,
)

__all__ = [
    "OBS",
    "Disc",
    "Obstacle",
    "Polygon",
    "Rect",
    "Region",
    "corridor",
    "deepest_point",
    "label_matrix",
    "label_sets_sparse",
    "labels_at",
    "line_length",
    "point_segment_distance",
    "segment_samples",
]
