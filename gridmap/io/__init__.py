"""Writers (and readers, for round trips and evaluation) of map files."""
