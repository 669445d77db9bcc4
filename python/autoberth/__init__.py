"""autoberth: dock a boat by itself."""
