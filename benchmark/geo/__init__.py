"""Geographic missions in (GeoJSON, KML in WGS84) and flight plans out (QGroundControl `.plan`, MAVLink
`.waypoints`, GeoJSON and KML of the routes), through one local metric projection."""
