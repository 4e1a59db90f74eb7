"""How a study says a level change in words.

One sign convention everywhere (JSON, tables, plots, verdicts): ``attenuation_db > 0`` means the
housing got quieter. A reader takes a minus sign for a reduction, so a negative attenuation is never
printed bare where words are read: it is said "louder by 6.5 dB".
"""
from __future__ import annotations


def level_change(attenuation_db: float, digits: int = 1) -> str:
    """'quieter by 6.5 dB', 'louder by 6.5 dB', or 'unchanged (within 0.05 dB)' when the change
    rounds to zero at ``digits`` decimals."""
    half = 0.5 * 10.0 ** -digits
    if abs(attenuation_db) < half:
        return f"unchanged (within {half:.{digits + 1}f} dB)"
    word = "quieter" if attenuation_db > 0 else "louder"
    return f"{word} by {abs(attenuation_db):.{digits}f} dB"
