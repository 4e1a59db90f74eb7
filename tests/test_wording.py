"""The sign convention in words (avc.wording): attenuation_db > 0 is quieter."""
import pytest

from avc.wording import level_change


@pytest.mark.parametrize("att, digits, words", [
    (6.5, 1, "quieter by 6.5 dB"), (-6.47, 1, "louder by 6.5 dB"), (-0.2416, 2, "louder by 0.24 dB"),
    (0.04, 1, "unchanged (within 0.05 dB)"), (-0.049, 1, "unchanged (within 0.05 dB)"),
    (0.05, 1, "quieter by 0.1 dB"), (0.0051, 4, "quieter by 0.0051 dB"), (0.0, 2, "unchanged (within 0.005 dB)"),
])
def test_level_change_words(att, digits, words):
    assert level_change(att, digits) == words
