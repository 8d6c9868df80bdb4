"""Report sections, one module each: ``section_<name>(ctx) -> Section``."""
