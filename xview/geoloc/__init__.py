"""Cross-view geolocalization (DESIGN §5): the database and map, one correction, its estimate, the matcher, re-localization."""
