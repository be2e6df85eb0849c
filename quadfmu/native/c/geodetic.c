/* pymap3d 3.x enu.enu2geodetic = ecef.enu2ecef then ecef.ecef2geodetic (You 2000, no
 * iteration), operation for operation as pymap3d performs them with numpy: a square of an
 * array is x*x (numpy's square), a power of a Python or numpy scalar is pow(), radians and
 * degrees multiply by pi/180 and 180/pi. tests/native checks it against pymap3d itself. */
#include <math.h>
#include "geodetic.h"
#include "quad_model.h"

static const double A = QUAD_WGS84_A, B = QUAD_WGS84_B;

static double radians(double x) { return x * (QUAD_PI / 180.0); }
static double degrees(double x) { return x * (180.0 / QUAD_PI); }

void quad_enu2geodetic(double east, double north, double up, double lat0, double lon0, double h0, double out[3])
{
    /* geodetic2ecef(lat0, lon0, h0) */
    const double lat = radians(lat0), lon = radians(lon0);
    const double n_radius = pow(A, 2.0) / hypot(A * cos(lat), B * sin(lat));
    const double x0 = (n_radius + h0) * cos(lat) * cos(lon);
    const double y0 = (n_radius + h0) * cos(lat) * sin(lon);
    const double z0 = (n_radius * pow(B / A, 2.0) + h0) * sin(lat);
    /* enu2uvw */
    const double t = cos(lat) * up - sin(lat) * north;
    const double w = sin(lat) * up + cos(lat) * north;
    const double u = cos(lon) * t - sin(lon) * east;
    const double v = sin(lon) * t + cos(lon) * east;
    const double x = x0 + u, y = y0 + v, z = z0 + w;
    /* ecef2geodetic(x, y, z) */
    const double r = sqrt(x * x + y * y + z * z);
    const double e = sqrt(pow(A, 2.0) - pow(B, 2.0));
    const double e2 = pow(e, 2.0), r2 = pow(r, 2.0);
    const double uu = sqrt(0.5 * (r2 - e2) + 0.5 * hypot(r2 - e2, 2 * e * z));
    const double hxy = hypot(x, y);
    const double hue = hypot(uu, e);
    double beta;
    if (uu == 0.0 || hxy == 0.0) { /* pymap3d's isclose(., 0) cases: at the poles or the centre */
        beta = z == 0.0 ? 0.0 : z > 0.0 ? QUAD_PI / 2 : -QUAD_PI / 2;
    } else {
        beta = atan(hue / uu * z / hxy);
        beta += ((B * uu - A * hue + e2) * sin(beta)) / (A * hue * 1 / cos(beta) - e2 * cos(beta));
    }
    const double lim = QUAD_PI / 2 - 2.220446049250313e-16;
    double lat_out = atan(A / B * tan(beta));
    if (beta >= lim) lat_out = QUAD_PI / 2;
    if (beta <= -lim) lat_out = -QUAD_PI / 2;
    const double lon_out = atan2(y, x);
    double cos_beta = cos(beta);
    if (beta >= lim || beta <= -lim) cos_beta = 0.0;
    double alt = hypot(z - B * sin(beta), hxy - A * cos_beta);
    if (x * x / pow(A, 2.0) + y * y / pow(A, 2.0) + z * z / pow(B, 2.0) < 1) alt = -alt;
    out[0] = degrees(lat_out);
    out[1] = degrees(lon_out);
    out[2] = alt;
}
