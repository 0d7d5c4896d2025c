"""Vehicles other than the Roam Air: parameter files from a spec sheet and a cell catalogue."""
