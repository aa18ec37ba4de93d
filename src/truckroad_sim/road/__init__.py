"""ISO 8608 roads: specification, generation, classification, files and plots.

This stage depends on numpy and scipy only (PyOpenCRG for ``.crg`` files and
matplotlib for plots are imported on use), so the estimator and real-log
workflows can use it without MuJoCo, Gymnasium or python-can.
"""

from truckroad_sim.road.classify import (
    BandValues,
    Classification,
    LineFit,
    band_average,
    classify,
    default_segment_length,
    fit_line,
    welch_psd,
)
from truckroad_sim.road.generate import ShapingFilterStream, generate, line_spectrum, make_rng
from truckroad_sim.road.iso8608 import (
    CLASS_NAMES,
    ISO_BAND,
    N0,
    Bands,
    RoadClass,
    Spectrum,
    band_variance,
    class_from_gd,
    class_table,
    frequency_bands,
    road_class,
)
from truckroad_sim.road.profile import RoadProfile, load_profile
from truckroad_sim.road.spec import Bump, Coherence, Laplace, Pothole, RoadSpec, Segment

__all__ = [
    "CLASS_NAMES",
    "ISO_BAND",
    "N0",
    "BandValues",
    "Bands",
    "Bump",
    "Classification",
    "Coherence",
    "Laplace",
    "LineFit",
    "Pothole",
    "RoadClass",
    "RoadProfile",
    "RoadSpec",
    "Segment",
    "ShapingFilterStream",
    "Spectrum",
    "band_average",
    "band_variance",
    "class_from_gd",
    "class_table",
    "classify",
    "default_segment_length",
    "fit_line",
    "frequency_bands",
    "generate",
    "line_spectrum",
    "load_profile",
    "make_rng",
    "road_class",
    "welch_psd",
]
