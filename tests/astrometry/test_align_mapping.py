"""``align`` of an ExposureWCS or a mapping returns ``{label: WCS}`` (issue 12, item 7)."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.coordinates import SkyCoord

import wfc3gwcs
from wfc3gwcs.astrometry import tangent_coordinates
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure


def _shifted(w, x, y, d):
    xi, eta = tangent_coordinates(w, x, y)
    return SkyCoord(*w.get_transform("tangent", "world")(xi + d[0], eta + d[1]), unit="deg")


@pytest.fixture(scope="module")
def exposure():
    return wcs_from_exposure(bundled_exposure_path())


def test_exposure_and_mapping_give_a_mapping_keyed_by_chip_label(exposure):
    rng = np.random.default_rng(3)
    d = (0.015, -0.02)
    xy, sky = {}, {}
    for label, w in exposure.wcs.items():
        x, y = rng.uniform(5, 4090, 50), rng.uniform(5, 2045, 50)
        xy[label], sky[label] = (x, y), _shifted(w, x, y, d)
    for given in (exposure, exposure.wcs):
        corrected, _ = wfc3gwcs.align(given, xy, sky, fit="shift")
        assert list(corrected) == ["SCI,1", "SCI,2"]
        for label, w in corrected.items():
            x, y = xy[label]
            sep = w.pixel_to_world(x, y).separation(sky[label]).to_value("mas")
            assert sep.max() < 1e-5
        with pytest.raises(TypeError, match=r"keyed by chip label.*'SCI,1', 'SCI,2'"):
            corrected[0]
    # lists in the exposure's order work as before; the result is still keyed by label
    corrected, _ = wfc3gwcs.align(exposure, list(xy.values()), list(sky.values()),
                                  fit="shift")
    assert list(corrected) == ["SCI,1", "SCI,2"]
    # a plain sequence of WCSs still gives a list
    listed, _ = wfc3gwcs.align(list(exposure.wcs.values()), list(xy.values()),
                               list(sky.values()), fit="shift")
    assert isinstance(listed, list) and len(listed) == 2
    only, _ = wfc3gwcs.align(exposure, {"SCI,2": xy["SCI,2"]}, {"SCI,2": sky["SCI,2"]},
                             fit="shift")
    assert list(only) == ["SCI,2"]
