/* sensors.gps_position: pymap3d 3.x's enu2geodetic on WGS-84, ported (not traced: pymap3d
 * computes on numpy arrays with masked assignments, which have no trace). */
#ifndef QUAD_GEODETIC_H
#define QUAD_GEODETIC_H

/* (lat deg, lon deg, alt m) of the point east, north, up of (lat0 deg, lon0 deg, h0 m) */
void quad_enu2geodetic(double east, double north, double up, double lat0, double lon0, double h0, double out[3]);

#endif
