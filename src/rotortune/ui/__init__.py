"""Live manual tuning in the browser: `Session` (gains by firmware name, one kernel run per
change) and the page's server (`rotortune.ui.server`, needs ``pip install rotortune[ui]``).

Examples
--------
>>> from rotortune.ui import Session
>>> [c.name for c in Session("kruk", structure="ardupilot").controls][:3]
['ATC_ANG_RLL_P', 'ATC_RAT_RLL_P', 'ATC_RAT_RLL_I']
"""
from rotortune.ui.session import Control, Session

__all__ = ["Control", "Session"]
