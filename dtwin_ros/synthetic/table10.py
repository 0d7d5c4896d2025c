"""The six bundled synthetic trips, shaped after the paper's Table 10 (Section 5.1).

Table 10 gives each trip's average speed, total distance, maximum absolute slope and maximum wind
speed; Tables 13-14 give the measured ranges of battery power (~6-10 kW) and motor speed (trips 1,
3, 4: ~1200-1450 rpm, i.e. a ~35-40 km/h swing while moving; trips 2, 5, 6: ~2900 rpm, i.e. stops
and peaks near 80 km/h). The target-speed points below follow that: the high-speed trips (1, 3, 4)
start in motion (Section 5.1) and slow down once or twice; the low-speed trips (2, 5, 6) start from
rest and stop at junctions. Trip 4 carries the "more frequent throttle modulation" of Figure 17
(a wobbling target and a sharper rider). Braking is electrical only (Section 5.1).

Choices that are not in the paper (estimates): the posture per trip (Table 9's rows: low-drag for
the fast trips 1 and 3, upright otherwise, upright with two people for trip 6), the nominal frontal
area per posture within Table 5's 0.78-0.93 m^2, the initial SoC, the mean slope of the
constant up/downhill trips (3: +3.5 deg, 4: -2.75 deg, so that Table 10's 5 deg is the steepest
stretch), the wind direction (south-east, Stellenbosch's summer wind), the routes' headings.
"""

from __future__ import annotations

from dtwin_ros.models.rider import RiderParams
from dtwin_ros.synthetic.generator import TripSpec

ONE_RIDER_KG = 229.2  # Table 5
WITH_PASSENGER_KG = 313.2  # Table 5
SOUTH_EAST_DEG = 135.0
# The paper's riders: "primarily full-throttle and hard electric braking events" (Section 5.3).
# Spelled out (not derived from DEFAULT_RIDER) so that retuning the twin's rider leaves the bags.
TRIP_RIDER = RiderParams(kp_per_mps=0.4, ki_per_m=0.04, integral_limit_m=20.0,
                         brake_margin_mps=0.5)
SHARP_RIDER = RiderParams(kp_per_mps=0.6, ki_per_m=0.1, integral_limit_m=20.0,
                          brake_margin_mps=1.0)

TRIPS: tuple[TripSpec, ...] = (
    TripSpec(
        name='trip1_flat_high_speed', seed=1001,
        description='Table 10 trip 1: flat, high speed, starts in motion, one rider, '
                    'low-drag posture, south-easterly wind.',
        distance_km=2.94, avg_speed_kmh=68.48, max_slope_deg=3.0, mean_slope_deg=0.0,
        wind_report_kmh=17.0, wind_from_deg=SOUTH_EAST_DEG, mass_kg=ONE_RIDER_KG, riders=1,
        posture='low_drag', frontal_area_m2=0.80, air_density_kgpm3=1.185, initial_soc=0.90,
        starts_in_motion=True, rider=TRIP_RIDER,
        speed_points=((0, 72), (35, 74), (50, 74), (62, 42), (70, 42), (100, 72), (155, 76)),
        heading_points=((0, 170), (1200, 170), (1400, 200), (3500, 200)),
        start_lat_deg=-33.935, start_lon_deg=18.862, start_alt_m=112.0),
    TripSpec(
        name='trip2_flat_low_speed', seed=1002,
        description='Table 10 trip 2: flat, low speed, from rest with one stop, one rider, '
                    'upright, south-easterly wind.',
        distance_km=1.99, avg_speed_kmh=39.97, max_slope_deg=2.0, mean_slope_deg=0.0,
        wind_report_kmh=17.0, wind_from_deg=SOUTH_EAST_DEG, mass_kg=ONE_RIDER_KG, riders=1,
        posture='upright', frontal_area_m2=0.85, air_density_kgpm3=1.188, initial_soc=0.85,
        starts_in_motion=False, rider=TRIP_RIDER,
        speed_points=((0, 0), (4, 0), (11, 45), (15, 48), (42, 51), (55, 0), (76, 0), (84, 50),
                      (96, 76), (124, 79), (144, 40), (156, 40), (170, 0), (179, 0)),
        heading_points=((0, 60), (700, 60), (760, 150), (2500, 150)),
        start_lat_deg=-33.932, start_lon_deg=18.860, start_alt_m=109.0),
    TripSpec(
        name='trip3_constant_uphill', seed=1003,
        description='Table 10 trip 3: constant uphill, starts in motion, one rider, '
                    'low-drag posture, no wind.',
        distance_km=4.75, avg_speed_kmh=64.15, max_slope_deg=5.0, mean_slope_deg=3.5,
        wind_report_kmh=0.0, wind_from_deg=0.0, mass_kg=ONE_RIDER_KG, riders=1,
        posture='low_drag', frontal_area_m2=0.80, air_density_kgpm3=1.182, initial_soc=0.90,
        starts_in_motion=True, rider=TRIP_RIDER,
        speed_points=((0, 66), (60, 68), (75, 48), (85, 48), (110, 66), (200, 68), (230, 72),
                      (267, 66)),
        heading_points=((0, 80), (1500, 80), (1700, 40), (3000, 40), (3200, 95), (5500, 95)),
        start_lat_deg=-33.928, start_lon_deg=18.875, start_alt_m=135.0),
    TripSpec(
        name='trip4_constant_downhill', seed=1004,
        description='Table 10 trip 4: constant downhill with frequent throttle modulation, '
                    'starts in motion, one rider, upright, no wind.',
        distance_km=2.08, avg_speed_kmh=66.28, max_slope_deg=5.0, mean_slope_deg=-2.75,
        wind_report_kmh=0.0, wind_from_deg=0.0, mass_kg=ONE_RIDER_KG, riders=1,
        posture='upright', frontal_area_m2=0.85, air_density_kgpm3=1.183, initial_soc=0.75,
        starts_in_motion=True,
        speed_points=((0, 60), (25, 72), (40, 78), (52, 58), (65, 55), (85, 72), (113, 68)),
        heading_points=((0, 275), (900, 275), (1100, 230), (2500, 230)),
        start_lat_deg=-33.915, start_lon_deg=18.905, start_alt_m=390.0,
        wobble_kmh=4.0, rider=SHARP_RIDER),
    TripSpec(
        name='trip5_flat_rider_only', seed=1005,
        description='Table 10 trip 5: flat, from rest with four stops, one rider, upright, '
                    'south-easterly wind.',
        distance_km=4.27, avg_speed_kmh=36.30, max_slope_deg=2.0, mean_slope_deg=0.0,
        wind_report_kmh=17.0, wind_from_deg=SOUTH_EAST_DEG, mass_kg=ONE_RIDER_KG, riders=1,
        posture='upright', frontal_area_m2=0.85, air_density_kgpm3=1.190, initial_soc=0.80,
        starts_in_motion=False, rider=TRIP_RIDER,
        speed_points=((0, 0), (5, 0), (13, 48), (58, 50), (71, 0), (90, 0), (98, 50), (110, 72),
                      (146, 74), (159, 30), (174, 30), (186, 0), (210, 0), (218, 50), (235, 80),
                      (258, 80), (279, 0), (298, 0), (306, 45), (362, 46), (375, 0), (388, 0),
                      (395, 35), (406, 35), (415, 0), (423, 0)),
        heading_points=((0, 20), (650, 20), (690, 110), (1800, 110), (1840, 200),
                        (3000, 200), (3040, 290), (5000, 290)),
        start_lat_deg=-33.930, start_lon_deg=18.858, start_alt_m=115.0),
    TripSpec(
        name='trip6_flat_rider_and_passenger', seed=1006,
        description='Table 10 trip 6: flat, from rest with three stops, rider and a passenger, '
                    'upright (two people), south-easterly wind.',
        distance_km=4.72, avg_speed_kmh=38.62, max_slope_deg=2.0, mean_slope_deg=0.0,
        wind_report_kmh=17.0, wind_from_deg=SOUTH_EAST_DEG, mass_kg=WITH_PASSENGER_KG,
        riders=2, posture='upright_two', frontal_area_m2=0.93, air_density_kgpm3=1.189,
        initial_soc=0.85, starts_in_motion=False, rider=TRIP_RIDER,
        speed_points=((0, 0), (5, 0), (15, 45), (22, 50), (66, 52), (79, 0), (104, 0), (114, 45),
                      (134, 76), (166, 80), (184, 48), (210, 48), (226, 0), (250, 0), (260, 45),
                      (280, 70), (316, 72), (331, 40), (388, 40), (403, 0), (440, 0)),
        heading_points=((0, 200), (1200, 200), (1240, 290), (2600, 290), (2640, 20),
                        (5500, 20)),
        start_lat_deg=-33.938, start_lon_deg=18.866, start_alt_m=104.0),
)

__all__ = ['TRIPS', 'TripSpec', 'RiderParams']
