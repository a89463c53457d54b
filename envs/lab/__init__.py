"""The chemistry lab of ROMAN / HIKER in MJX and C MuJoCo (not yet there: see issue 3)."""
