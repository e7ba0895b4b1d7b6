"""Input shaping in one place: the `Shaper` pytree and its vibration curve, the closed forms
(ZV family, MZV), the EI family solved from its conditions, and robust shapers designed by
gradient (the shortest for given bands, the widest band for a given duration)."""

from ._ei import BAND_SEARCH_MAX as BAND_SEARCH_MAX
from ._ei import ei as ei
from ._ei import ei_family as ei_family
from ._ei import insensitivity_band as insensitivity_band
from ._ei import three_hump_ei as three_hump_ei
from ._ei import two_hump_ei as two_hump_ei
from ._ei import validate_vtol as validate_vtol
from ._gradient import RobustShaper as RobustShaper
from ._gradient import shortest_shaper as shortest_shaper
from ._gradient import validate_bands as validate_bands
from ._gradient import widest_band as widest_band
from ._named import NAMED as NAMED
from ._named import named_shaper as named_shaper
from ._shaper import Shaper as Shaper
from ._shaper import checked_shaper as checked_shaper
from ._shaper import convolve as convolve
from ._shaper import pad_shaper as pad_shaper
from ._shaper import residual_vibration as residual_vibration
from ._shaper import shaped_step as shaped_step
from ._shaper import validate_mode as validate_mode
from ._shaper import vibration_components as vibration_components
from ._zv import mzv as mzv
from ._zv import zv as zv
from ._zv import zvd as zvd
from ._zv import zvd_family as zvd_family
from ._zv import zvdd as zvdd
