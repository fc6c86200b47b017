"""Pictures and viewer exports of the memory (matplotlib PNGs; rerun recordings)."""
