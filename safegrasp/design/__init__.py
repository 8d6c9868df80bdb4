"""Design files: the schema, the validated :class:`Design`, the jaws' motion.

A design is one TOML description of a grasp (``designs/README.md`` has the
full schema with units); :func:`load_design` reads and validates it.
"""
from ..errors import DesignError
from .design import Design, design_from_dict, dumps_toml, load_design, parse_set
from .motion import final_acceleration, motion_segments, peak_acceleration
from .schema import SCHEMA, format_value, split_key

__all__ = ["Design", "DesignError", "load_design", "design_from_dict", "parse_set", "dumps_toml", "SCHEMA",
           "format_value", "split_key", "motion_segments", "peak_acceleration", "final_acceleration"]
