//! Solar ephemeris: the sun's position seen from a point on the earth at a UTC instant.
//!
//! # Algorithm
//! The Solar Position Algorithm (SPA) of the U.S. National Renewable Energy Laboratory,
//! implemented step by step after `[SPA]` section 3 (equation numbers below are SPA's):
//!
//! 1. Julian day (UT) from Unix time, Julian ephemeris day `JDE = JD + dT/86400` with the
//!    TT - UT1 estimate `dT` of [`delta_t_s`] (eqs. 4-7).
//! 2. Earth heliocentric longitude `L`, latitude `B` and radius vector `R` from the abridged
//!    VSOP87 series of `[SPA]` Table A4.2 (eqs. 9-12).
//! 3. Geocentric longitude `Theta = L + 180 deg` and latitude `beta = -B` (eqs. 13-14).
//! 4. Nutation in longitude `dpsi` and obliquity `deps` (IAU 1980 theory, 63 terms of
//!    Table A4.3, eqs. 15-23) and the true obliquity of the ecliptic `eps` (eqs. 24-25).
//! 5. Aberration `dtau`, apparent longitude `lambda`, apparent sidereal time at Greenwich `nu`,
//!    geocentric right ascension `alpha` and declination `delta` (eqs. 26-34).
//! 6. Local hour angle `H`, topocentric parallax correction (observer at sea level on the
//!    reference ellipsoid), topocentric declination `delta'` and hour angle `H'`
//!    (eqs. 35-40).
//! 7. Topocentric elevation (no refraction) and azimuth (eqs. 41, 44-46), here taken from
//!    the ENU unit vector toward the sun.
//!
//! # Frames and units
//! - Input latitude and longitude are geodetic (WGS-84 / SPA's ellipsoid), in degrees,
//!   latitude north positive, longitude **east positive**.
//! - Time is UTC as Unix seconds; it is used as UT1 (|UT1 - UTC| < 0.9 s, i.e. at most
//!   0.004 deg of hour angle).
//! - Output angles are in radians: elevation above the geometric horizon with **no
//!   atmospheric refraction**, azimuth clockwise from true north in `[0, 2 pi)`.
//! - [`SunPosition::dir_enu`] is the unit vector toward the sun in the local
//!   east-north-up frame at the observer.
//!
//! # Accuracy
//! `[SPA]` states +/-0.0003 deg for the years -2000 to 6000, given the true `dT`. The
//! [`delta_t_s`] polynomial differs from the observed value by a few seconds around 2025,
//! which moves the sun by less than 1e-4 deg. The test below checks the worked example of
//! `[SPA]` Table A5.1 to 1e-5 deg and a reference fixture to 0.05 deg.
//!
//! # References
//! - `[SPA]` I. Reda, A. Andreas, "Solar Position Algorithm for Solar Radiation
//!   Applications", NREL/TP-560-34302, revised January 2008 (Solar Energy 76(5), 2004).
//! - `[Meeus]` J. Meeus, "Astronomical Algorithms", 2nd ed., Willmann-Bell, 1998,
//!   chapters 22 (nutation), 25 (solar coordinates) and 32 (VSOP87).
//! - `[EM]` F. Espenak, J. Meeus, "Five Millennium Canon of Solar Eclipses: -1999 to +3000",
//!   NASA/TP-2006-214141, section 2.6 (polynomial expressions for Delta T).

/// Solar constant at 1 AU used for [`SunPosition::extra_w_m2`], W/m^2.
const SOLAR_CONSTANT_W_M2: f64 = 1367.0;
/// Julian day (UT) of the Unix epoch 1970-01-01T00:00:00Z, days.
const UNIX_EPOCH_JD: f64 = 2_440_587.5;
/// Julian day of the J2000.0 epoch, days.
const J2000_JD: f64 = 2_451_545.0;
/// Seconds per day, s.
const SECONDS_PER_DAY: f64 = 86_400.0;
/// Unix time of JD 2451545.0 (2000-01-01T12:00:00 UT), s (= 946 728 000 s).
const J2000_UNIX_S: f64 = (J2000_JD - UNIX_EPOCH_JD) * SECONDS_PER_DAY;
/// Days per Julian century.
const DAYS_PER_JULIAN_CENTURY: f64 = 36_525.0;
/// Earth equatorial radius used by `[SPA]` eq. 38-39, m.
const EARTH_EQUATORIAL_RADIUS_M: f64 = 6_378_140.0;
/// Polar-to-equatorial axis ratio `b/a` of the earth ellipsoid, `[SPA]` eq. 37.
const EARTH_AXIS_RATIO: f64 = 0.996_647_19;

/// Sun position seen from a point on the earth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SunPosition {
    /// Geometric (no refraction) elevation above the horizon, rad.
    pub elevation_rad: f64,
    /// Azimuth clockwise from true north, rad, in [0, 2 pi).
    pub azimuth_rad: f64,
    /// Top-of-atmosphere normal irradiance, W/m^2, with solar constant 1367 W/m^2 scaled by (1 AU / R)^2.
    pub extra_w_m2: f64,
    /// Earth-sun distance, AU.
    pub distance_au: f64,
    /// Unit vector toward the sun in local ENU (east, north, up).
    pub dir_enu: [f64; 3],
}

/// Sun position for an observer at sea level, by the NREL SPA (see the module doc).
///
/// `lat_deg`: geodetic latitude, deg, north positive, in `[-90, 90]`.
/// `lon_deg`: longitude, deg, east positive (any finite value; it is wrapped).
/// `unix_time_s`: seconds since 1970-01-01T00:00:00Z (UTC; leap seconds ignored).
///
/// Returns None when an input is not finite or latitude is outside [-90, 90] (or, for
/// absurd times far outside the algorithm's validity, when the result is not finite).
pub fn sun_position(lat_deg: f64, lon_deg: f64, unix_time_s: f64) -> Option<SunPosition> {
    if !(lat_deg.is_finite() && lon_deg.is_finite() && unix_time_s.is_finite()) {
        return None;
    }
    if !(-90.0..=90.0).contains(&lat_deg) {
        return None;
    }
    let days_ut = (unix_time_s - J2000_UNIX_S) / SECONDS_PER_DAY;
    let dt_s = delta_t_s(decimal_year(days_ut));
    let geo = geocentric_sun(days_ut, dt_s);
    let topo = topocentric_sun(&geo, lat_deg, lon_deg, 0.0);

    let pos = SunPosition {
        elevation_rad: topo.elevation_deg.to_radians(),
        azimuth_rad: wrap_tau(topo.azimuth_deg.to_radians()),
        extra_w_m2: SOLAR_CONSTANT_W_M2 / (geo.r_au * geo.r_au),
        distance_au: geo.r_au,
        dir_enu: topo.dir_enu,
    };
    let finite = pos.elevation_rad.is_finite()
        && pos.azimuth_rad.is_finite()
        && pos.extra_w_m2.is_finite()
        && pos.distance_au.is_finite()
        && pos.dir_enu.iter().all(|c| c.is_finite());
    finite.then_some(pos)
}

/// Estimate of `Delta T = TT - UT1`, s, for a decimal `year` (e.g. 2026.5), by the
/// Espenak-Meeus polynomials `[EM]` (valid -1999 to +3000, with their long-term parabola
/// outside).
///
/// Around 2020-2030 the polynomial gives 71.6-77.6 s, a few seconds above the observed
/// ~69 s; the effect on the sun position is below 1e-4 deg. A non-finite `year` gives NaN.
pub fn delta_t_s(year: f64) -> f64 {
    let y = year;
    // Long-term parabola [EM] eq. for y < -500 and y > 2150.
    let long_term = |y: f64| {
        let u = (y - 1820.0) / 100.0;
        -20.0 + 32.0 * u * u
    };
    if y < -500.0 {
        long_term(y)
    } else if y < 500.0 {
        let u = y / 100.0;
        horner(
            u,
            &[
                10583.6,
                -1014.41,
                33.78311,
                -5.952053,
                -0.1798452,
                0.022174192,
                0.0090316521,
            ],
        )
    } else if y < 1600.0 {
        let u = (y - 1000.0) / 100.0;
        horner(
            u,
            &[
                1574.2,
                -556.01,
                71.23472,
                0.319781,
                -0.8503463,
                -0.005050998,
                0.0083572073,
            ],
        )
    } else if y < 1700.0 {
        let t = y - 1600.0;
        horner(t, &[120.0, -0.9808, -0.01532, 1.0 / 7129.0])
    } else if y < 1800.0 {
        let t = y - 1700.0;
        horner(
            t,
            &[8.83, 0.1603, -0.0059285, 0.00013336, -1.0 / 1_174_000.0],
        )
    } else if y < 1860.0 {
        let t = y - 1800.0;
        horner(
            t,
            &[
                13.72,
                -0.332447,
                0.0068612,
                0.0041116,
                -0.00037436,
                0.0000121272,
                -0.0000001699,
                0.000000000875,
            ],
        )
    } else if y < 1900.0 {
        let t = y - 1860.0;
        horner(
            t,
            &[
                7.62,
                0.5737,
                -0.251754,
                0.01680668,
                -0.0004473624,
                1.0 / 233_174.0,
            ],
        )
    } else if y < 1920.0 {
        let t = y - 1900.0;
        horner(t, &[-2.79, 1.494119, -0.0598939, 0.0061966, -0.000197])
    } else if y < 1941.0 {
        let t = y - 1920.0;
        horner(t, &[21.20, 0.84493, -0.076100, 0.0020936])
    } else if y < 1961.0 {
        let t = y - 1950.0;
        horner(t, &[29.07, 0.407, -1.0 / 233.0, 1.0 / 2547.0])
    } else if y < 1986.0 {
        let t = y - 1975.0;
        horner(t, &[45.45, 1.067, -1.0 / 260.0, -1.0 / 718.0])
    } else if y < 2005.0 {
        let t = y - 2000.0;
        horner(
            t,
            &[
                63.86,
                0.3345,
                -0.060374,
                0.0017275,
                0.000651814,
                0.00002373599,
            ],
        )
    } else if y < 2050.0 {
        let t = y - 2000.0;
        horner(t, &[62.92, 0.32217, 0.005589])
    } else if y < 2150.0 {
        long_term(y) - 0.5628 * (2150.0 - y)
    } else {
        long_term(y)
    }
}

/// Parses a UTC timestamp `YYYY-MM-DDTHH:MM:SS[.fff]Z` (RFC 3339 with `Z`; `t`/`z` also
/// accepted, any number of fraction digits) into Unix seconds.
///
/// Seconds may be `60` (a leap second), which maps to the next minute's second 0, as in
/// POSIX time. Returns None for any other form or an invalid calendar date or time.
pub fn parse_utc_iso8601(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let digits = |from: usize, len: usize| -> Option<i64> {
        let field = b.get(from..from + len)?;
        field.iter().try_fold(0_i64, |acc, &c| {
            c.is_ascii_digit().then(|| acc * 10 + i64::from(c - b'0'))
        })
    };
    let is = |at: usize, allowed: &[u8]| b.get(at).is_some_and(|c| allowed.contains(c));

    let year = digits(0, 4)?;
    let month = digits(5, 2)?;
    let day = digits(8, 2)?;
    let hour = digits(11, 2)?;
    let minute = digits(14, 2)?;
    let second = digits(17, 2)?;
    if !(is(4, b"-") && is(7, b"-") && is(10, b"Tt") && is(13, b":") && is(16, b":")) {
        return None;
    }
    if !(1..=12).contains(&month)
        || day < 1
        || day > days_in_month(year, month)
        || hour > 23
        || minute > 59
        || second > 60
    {
        return None;
    }

    // Optional fraction, then the mandatory `Z` as the last byte.
    let rest = b.get(19..)?;
    let (zone, body) = rest.split_last()?;
    if !matches!(zone, b'Z' | b'z') {
        return None;
    }
    let mut fraction_s = 0.0;
    if let Some((dot, frac_digits)) = body.split_first() {
        if *dot != b'.' || frac_digits.is_empty() {
            return None;
        }
        let mut scale = 0.1;
        for &c in frac_digits {
            if !c.is_ascii_digit() {
                return None;
            }
            fraction_s += f64::from(c - b'0') * scale;
            scale *= 0.1;
        }
    }

    let days = days_from_civil(year, month, day);
    let whole_s = days * 86_400 + hour * 3600 + minute * 60 + second;
    // Exact in f64 for any 4-digit year (|whole_s| < 2^53).
    Some(whole_s as f64 + fraction_s)
}

/// One term `A cos(B + C x)` of a periodic series: `[A, B (rad), C (rad per unit of x)]`.
type Term = [f64; 3];

/// Geocentric apparent sun, the output of `[SPA]` steps 3.1-3.9.
#[derive(Debug, Clone, Copy)]
struct Geocentric {
    /// Earth-sun distance `R`, AU.
    r_au: f64,
    /// Apparent sidereal time at Greenwich `nu`, deg, in [0, 360).
    nu_deg: f64,
    /// Geocentric right ascension `alpha`, deg, in [0, 360).
    alpha_deg: f64,
    /// Geocentric declination `delta`, deg.
    delta_deg: f64,
}

/// Topocentric sun, the output of `[SPA]` steps 3.10-3.14.
#[derive(Debug, Clone, Copy)]
struct Topocentric {
    /// Observer local hour angle `H'` (topocentric), deg, in [0, 360) up to the small
    /// parallax correction.
    #[cfg_attr(not(test), allow(dead_code))]
    hour_angle_deg: f64,
    /// Topocentric declination `delta'`, deg.
    #[cfg_attr(not(test), allow(dead_code))]
    delta_deg: f64,
    /// Topocentric elevation without refraction `e0`, deg.
    elevation_deg: f64,
    /// Topocentric azimuth clockwise from north, deg, in (-180, 180].
    azimuth_deg: f64,
    /// Unit vector toward the sun, local ENU.
    dir_enu: [f64; 3],
}

/// Decimal year from days since J2000.0 (UT); 2000.0 is 2000-01-01T00:00.
fn decimal_year(days_ut: f64) -> f64 {
    2000.0 + (days_ut + 0.5) / 365.2425
}

/// `[SPA]` steps 3.1-3.9: the geocentric apparent sun for `days_ut` days since
/// JD 2451545.0 (UT) and `delta_t_s` = TT - UT1.
fn geocentric_sun(days_ut: f64, delta_t_s: f64) -> Geocentric {
    // Julian century (UT) and ephemeris century / millennium (TT), eqs. 5-7.
    let jc = days_ut / DAYS_PER_JULIAN_CENTURY;
    let jce = (days_ut + delta_t_s / SECONDS_PER_DAY) / DAYS_PER_JULIAN_CENTURY;
    let jme = jce / 10.0;

    let (l_deg, b_deg, r_au) = earth_heliocentric(jme);
    // Geocentric longitude and latitude, eqs. 13-14.
    let theta_deg = wrap_360(l_deg + 180.0);
    let beta_deg = -b_deg;

    let (dpsi_deg, deps_deg) = nutation(jce);
    let eps_deg = true_obliquity_deg(jme, deps_deg);

    // Aberration correction, eq. 26, and apparent sun longitude, eq. 27.
    let dtau_deg = -20.4898 / (3600.0 * r_au);
    let lambda_deg = theta_deg + dpsi_deg + dtau_deg;

    // Apparent sidereal time at Greenwich, eqs. 28-29.
    let nu0_deg = wrap_360(
        280.460_618_37 + 360.985_647_366_29 * days_ut + 0.000_387_933 * jc * jc
            - jc * jc * jc / 38_710_000.0,
    );
    let eps = eps_deg.to_radians();
    let nu_deg = wrap_360(nu0_deg + dpsi_deg * eps.cos());

    // Geocentric right ascension and declination, eqs. 30-31.
    let lambda = lambda_deg.to_radians();
    let beta = beta_deg.to_radians();
    let alpha_deg = wrap_360(
        (lambda.sin() * eps.cos() - beta.tan() * eps.sin())
            .atan2(lambda.cos())
            .to_degrees(),
    );
    let delta_deg = (beta.sin() * eps.cos() + beta.cos() * eps.sin() * lambda.sin())
        .asin()
        .to_degrees();

    Geocentric {
        r_au,
        nu_deg,
        alpha_deg,
        delta_deg,
    }
}

/// `[SPA]` steps 3.10-3.14 for an observer at geodetic `lat_deg`, east longitude `lon_deg`
/// and height `elevation_m` above the ellipsoid.
fn topocentric_sun(geo: &Geocentric, lat_deg: f64, lon_deg: f64, elevation_m: f64) -> Topocentric {
    // Local hour angle, eq. 32.
    let h = wrap_360(geo.nu_deg + lon_deg - geo.alpha_deg).to_radians();
    let delta = geo.delta_deg.to_radians();
    let phi = lat_deg.to_radians();

    // Equatorial horizontal parallax, eq. 33, and the observer's geocentric terms, eqs. 34-36.
    let xi = (8.794 / (3600.0 * geo.r_au)).to_radians();
    let u = (EARTH_AXIS_RATIO * phi.sin()).atan2(phi.cos());
    let height_ratio = elevation_m / EARTH_EQUATORIAL_RADIUS_M;
    let x = u.cos() + height_ratio * phi.cos();
    let y = EARTH_AXIS_RATIO * u.sin() + height_ratio * phi.sin();

    // Parallax in right ascension, eq. 37, topocentric declination and hour angle, eqs. 39-40.
    let denom = delta.cos() - x * xi.sin() * h.cos();
    let dalpha = (-x * xi.sin() * h.sin()).atan2(denom);
    let delta_t = ((delta.sin() - y * xi.sin()) * dalpha.cos()).atan2(denom);
    let h_t = h - dalpha;

    // Unit vector toward the sun in ENU (equivalent to eqs. 41 and 44-46).
    let (sin_phi, cos_phi) = phi.sin_cos();
    let (sin_d, cos_d) = delta_t.sin_cos();
    let (sin_h, cos_h) = h_t.sin_cos();
    let east = -cos_d * sin_h;
    let north = cos_phi * sin_d - sin_phi * cos_d * cos_h;
    let up = sin_phi * sin_d + cos_phi * cos_d * cos_h;
    let norm = (east * east + north * north + up * up).sqrt();
    let dir_enu = [east / norm, north / norm, up / norm];
    let horizontal = dir_enu[0].hypot(dir_enu[1]);

    Topocentric {
        hour_angle_deg: h_t.to_degrees(),
        delta_deg: delta_t.to_degrees(),
        elevation_deg: dir_enu[2].atan2(horizontal).to_degrees(),
        azimuth_deg: dir_enu[0].atan2(dir_enu[1]).to_degrees(),
        dir_enu,
    }
}

/// Earth heliocentric longitude `L` (deg, [0, 360)), latitude `B` (deg) and radius vector
/// `R` (AU) at `jme` Julian ephemeris millennia from J2000.0, `[SPA]` eqs. 9-12.
fn earth_heliocentric(jme: f64) -> (f64, f64, f64) {
    let l_rad = series_polynomial(&EARTH_L, jme) / 1e8;
    let b_rad = series_polynomial(&EARTH_B, jme) / 1e8;
    let r_au = series_polynomial(&EARTH_R, jme) / 1e8;
    (wrap_360(l_rad.to_degrees()), b_rad.to_degrees(), r_au)
}

/// `sum_i S_i(x) x^i` where `S_i(x) = sum_j A_ij cos(B_ij + C_ij x)`, `[SPA]` eqs. 9-11.
fn series_polynomial(series: &[&[Term]], x: f64) -> f64 {
    series.iter().rev().fold(0.0, |acc, terms| {
        let s: f64 = terms.iter().map(|t| t[0] * (t[1] + t[2] * x).cos()).sum();
        acc * x + s
    })
}

/// Nutation in longitude `dpsi` and in obliquity `deps`, both deg, at `jce` Julian
/// ephemeris centuries from J2000.0, `[SPA]` eqs. 15-23 (IAU 1980, Table A4.3).
fn nutation(jce: f64) -> (f64, f64) {
    // Fundamental arguments X0..X4 (D, M, M', F, Omega), deg, eqs. 15-19.
    let mut x_rad = [0.0; 5];
    for (x, c) in x_rad.iter_mut().zip(NUTATION_ARGS.iter()) {
        *x = horner(jce, c).to_radians();
    }
    let (mut dpsi, mut deps) = (0.0, 0.0);
    for (y, [a, b, c, d]) in NUTATION_TERMS.iter() {
        let arg: f64 = y
            .iter()
            .zip(x_rad.iter())
            .map(|(&yi, &xi)| f64::from(yi) * xi)
            .sum();
        dpsi += (a + b * jce) * arg.sin();
        deps += (c + d * jce) * arg.cos();
    }
    // Table units are 0.0001 arcsec, eqs. 22-23.
    (dpsi / 36_000_000.0, deps / 36_000_000.0)
}

/// True obliquity of the ecliptic `eps = eps0 + deps`, deg, `[SPA]` eqs. 24-25
/// (Laskar's polynomial in `U = JME / 10`).
fn true_obliquity_deg(jme: f64, deps_deg: f64) -> f64 {
    let u = jme / 10.0;
    let eps0_arcsec = horner(
        u,
        &[
            84381.448, -4680.93, -1.55, 1999.25, -51.38, -249.67, -39.05, 7.12, 27.87, 5.79, 2.45,
        ],
    );
    eps0_arcsec / 3600.0 + deps_deg
}

/// Polynomial `c[0] + c[1] x + c[2] x^2 + ...` by Horner's rule.
fn horner(x: f64, c: &[f64]) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * x + ci)
}

/// Angle in degrees wrapped to [0, 360).
fn wrap_360(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}

/// Angle in radians wrapped to [0, 2 pi).
fn wrap_tau(rad: f64) -> f64 {
    let w = rad.rem_euclid(std::f64::consts::TAU);
    if w >= std::f64::consts::TAU {
        0.0
    } else {
        w
    }
}

/// Days from 1970-01-01 to the proleptic Gregorian date (H. Hinnant's `days_from_civil`).
fn days_from_civil(year: i64, month: i64, day: i64) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Number of days in `month` (1-12) of the proleptic Gregorian `year`.
fn days_in_month(year: i64, month: i64) -> i64 {
    match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 => {
            let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
            if leap {
                29
            } else {
                28
            }
        }
        _ => 0,
    }
}

/// `[SPA]` Table A4.2, Earth heliocentric longitude terms L0..L5, `[A, B, C]`.
const EARTH_L: [&[Term]; 6] = [&L0, &L1, &L2, &L3, &L4, &L5];
/// `[SPA]` Table A4.2, Earth heliocentric latitude terms B0..B1.
const EARTH_B: [&[Term]; 2] = [&B0, &B1];
/// `[SPA]` Table A4.2, Earth radius vector terms R0..R4.
const EARTH_R: [&[Term]; 5] = [&R0, &R1, &R2, &R3, &R4];

const L0: [Term; 64] = [
    [175347046.0, 0.0, 0.0],
    [3341656.0, 4.6692568, 6283.07585],
    [34894.0, 4.6261, 12566.1517],
    [3497.0, 2.7441, 5753.3849],
    [3418.0, 2.8289, 3.5231],
    [3136.0, 3.6277, 77713.7715],
    [2676.0, 4.4181, 7860.4194],
    [2343.0, 6.1352, 3930.2097],
    [1324.0, 0.7425, 11506.7698],
    [1273.0, 2.0371, 529.691],
    [1199.0, 1.1096, 1577.3435],
    [990.0, 5.233, 5884.927],
    [902.0, 2.045, 26.298],
    [857.0, 3.508, 398.149],
    [780.0, 1.179, 5223.694],
    [753.0, 2.533, 5507.553],
    [505.0, 4.583, 18849.228],
    [492.0, 4.205, 775.523],
    [357.0, 2.92, 0.067],
    [317.0, 5.849, 11790.629],
    [284.0, 1.899, 796.298],
    [271.0, 0.315, 10977.079],
    [243.0, 0.345, 5486.778],
    [206.0, 4.806, 2544.314],
    [205.0, 1.869, 5573.143],
    [202.0, 2.458, 6069.777],
    [156.0, 0.833, 213.299],
    [132.0, 3.411, 2942.463],
    [126.0, 1.083, 20.775],
    [115.0, 0.645, 0.98],
    [103.0, 0.636, 4694.003],
    [102.0, 0.976, 15720.839],
    [102.0, 4.267, 7.114],
    [99.0, 6.21, 2146.17],
    [98.0, 0.68, 155.42],
    [86.0, 5.98, 161000.69],
    [85.0, 1.3, 6275.96],
    [85.0, 3.67, 71430.7],
    [80.0, 1.81, 17260.15],
    [79.0, 3.04, 12036.46],
    [75.0, 1.76, 5088.63],
    [74.0, 3.5, 3154.69],
    [74.0, 4.68, 801.82],
    [70.0, 0.83, 9437.76],
    [62.0, 3.98, 8827.39],
    [61.0, 1.82, 7084.9],
    [57.0, 2.78, 6286.6],
    [56.0, 4.39, 14143.5],
    [56.0, 3.47, 6279.55],
    [52.0, 0.19, 12139.55],
    [52.0, 1.33, 1748.02],
    [51.0, 0.28, 5856.48],
    [49.0, 0.49, 1194.45],
    [41.0, 5.37, 8429.24],
    [41.0, 2.4, 19651.05],
    [39.0, 6.17, 10447.39],
    [37.0, 6.04, 10213.29],
    [37.0, 2.57, 1059.38],
    [36.0, 1.71, 2352.87],
    [36.0, 1.78, 6812.77],
    [33.0, 0.59, 17789.85],
    [30.0, 0.44, 83996.85],
    [30.0, 2.74, 1349.87],
    [25.0, 3.16, 4690.48],
];

const L1: [Term; 34] = [
    [628331966747.0, 0.0, 0.0],
    [206059.0, 2.678235, 6283.07585],
    [4303.0, 2.6351, 12566.1517],
    [425.0, 1.59, 3.523],
    [119.0, 5.796, 26.298],
    [109.0, 2.966, 1577.344],
    [93.0, 2.59, 18849.23],
    [72.0, 1.14, 529.69],
    [68.0, 1.87, 398.15],
    [67.0, 4.41, 5507.55],
    [59.0, 2.89, 5223.69],
    [56.0, 2.17, 155.42],
    [45.0, 0.4, 796.3],
    [36.0, 0.47, 775.52],
    [29.0, 2.65, 7.11],
    [21.0, 5.34, 0.98],
    [19.0, 1.85, 5486.78],
    [19.0, 4.97, 213.3],
    [17.0, 2.99, 6275.96],
    [16.0, 0.03, 2544.31],
    [16.0, 1.43, 2146.17],
    [15.0, 1.21, 10977.08],
    [12.0, 2.83, 1748.02],
    [12.0, 3.26, 5088.63],
    [12.0, 5.27, 1194.45],
    [12.0, 2.08, 4694.0],
    [11.0, 0.77, 553.57],
    [10.0, 1.3, 6286.6],
    [10.0, 4.24, 1349.87],
    [9.0, 2.7, 242.73],
    [9.0, 5.64, 951.72],
    [8.0, 5.3, 2352.87],
    [6.0, 2.65, 9437.76],
    [6.0, 4.67, 4690.48],
];

const L2: [Term; 20] = [
    [52919.0, 0.0, 0.0],
    [8720.0, 1.0721, 6283.0758],
    [309.0, 0.867, 12566.152],
    [27.0, 0.05, 3.52],
    [16.0, 5.19, 26.3],
    [16.0, 3.68, 155.42],
    [10.0, 0.76, 18849.23],
    [9.0, 2.06, 77713.77],
    [7.0, 0.83, 775.52],
    [5.0, 4.66, 1577.34],
    [4.0, 1.03, 7.11],
    [4.0, 3.44, 5573.14],
    [3.0, 5.14, 796.3],
    [3.0, 6.05, 5507.55],
    [3.0, 1.19, 242.73],
    [3.0, 6.12, 529.69],
    [3.0, 0.31, 398.15],
    [3.0, 2.28, 553.57],
    [2.0, 4.38, 5223.69],
    [2.0, 3.75, 0.98],
];

const L3: [Term; 7] = [
    [289.0, 5.844, 6283.076],
    [35.0, 0.0, 0.0],
    [17.0, 5.49, 12566.15],
    [3.0, 5.2, 155.42],
    [1.0, 4.72, 3.52],
    [1.0, 5.3, 18849.23],
    [1.0, 5.97, 242.73],
];

// The table's rounded phases 3.14 / 3.142 are kept as published, not replaced by pi.
#[allow(clippy::approx_constant)]
const L4: [Term; 3] = [
    [114.0, 3.142, 0.0],
    [8.0, 4.13, 6283.08],
    [1.0, 3.84, 12566.15],
];

// The table's rounded phases 3.14 / 3.142 are kept as published, not replaced by pi.
#[allow(clippy::approx_constant)]
const L5: [Term; 1] = [[1.0, 3.14, 0.0]];

const B0: [Term; 5] = [
    [280.0, 3.199, 84334.662],
    [102.0, 5.422, 5507.553],
    [80.0, 3.88, 5223.69],
    [44.0, 3.7, 2352.87],
    [32.0, 4.0, 1577.34],
];

const B1: [Term; 2] = [[9.0, 3.9, 5507.55], [6.0, 1.73, 5223.69]];

const R0: [Term; 40] = [
    [100013989.0, 0.0, 0.0],
    [1670700.0, 3.0984635, 6283.07585],
    [13956.0, 3.05525, 12566.1517],
    [3084.0, 5.1985, 77713.7715],
    [1628.0, 1.1739, 5753.3849],
    [1576.0, 2.8469, 7860.4194],
    [925.0, 5.453, 11506.77],
    [542.0, 4.564, 3930.21],
    [472.0, 3.661, 5884.927],
    [346.0, 0.964, 5507.553],
    [329.0, 5.9, 5223.694],
    [307.0, 0.299, 5573.143],
    [243.0, 4.273, 11790.629],
    [212.0, 5.847, 1577.344],
    [186.0, 5.022, 10977.079],
    [175.0, 3.012, 18849.228],
    [110.0, 5.055, 5486.778],
    [98.0, 0.89, 6069.78],
    [86.0, 5.69, 15720.84],
    [86.0, 1.27, 161000.69],
    [65.0, 0.27, 17260.15],
    [63.0, 0.92, 529.69],
    [57.0, 2.01, 83996.85],
    [56.0, 5.24, 71430.7],
    [49.0, 3.25, 2544.31],
    [47.0, 2.58, 775.52],
    [45.0, 5.54, 9437.76],
    [43.0, 6.01, 6275.96],
    [39.0, 5.36, 4694.0],
    [38.0, 2.39, 8827.39],
    [37.0, 0.83, 19651.05],
    [37.0, 4.9, 12139.55],
    [36.0, 1.67, 12036.46],
    [35.0, 1.84, 2942.46],
    [33.0, 0.24, 7084.9],
    [32.0, 0.18, 5088.63],
    [32.0, 1.78, 398.15],
    [28.0, 1.21, 6286.6],
    [28.0, 1.9, 6279.55],
    [26.0, 4.59, 10447.39],
];

// The table's rounded phases 3.14 / 3.142 are kept as published, not replaced by pi.
#[allow(clippy::approx_constant)]
const R1: [Term; 10] = [
    [103019.0, 1.10749, 6283.07585],
    [1721.0, 1.0644, 12566.1517],
    [702.0, 3.142, 0.0],
    [32.0, 1.02, 18849.23],
    [31.0, 2.84, 5507.55],
    [25.0, 1.32, 5223.69],
    [18.0, 1.42, 1577.34],
    [10.0, 5.91, 10977.08],
    [9.0, 1.42, 6275.96],
    [9.0, 0.27, 5486.78],
];

// The table's rounded phases 3.14 / 3.142 are kept as published, not replaced by pi.
#[allow(clippy::approx_constant)]
const R2: [Term; 6] = [
    [4359.0, 5.7846, 6283.0758],
    [124.0, 5.579, 12566.152],
    [12.0, 3.14, 0.0],
    [9.0, 3.63, 77713.77],
    [6.0, 1.87, 5573.14],
    [3.0, 5.47, 18849.23],
];

const R3: [Term; 2] = [[145.0, 4.273, 6283.076], [7.0, 3.92, 12566.15]];

const R4: [Term; 1] = [[4.0, 2.56, 6283.08]];

/// `[SPA]` eqs. 15-19: fundamental arguments X0..X4 (mean elongation of the moon `D`, mean
/// anomaly of the sun `M`, of the moon `M'`, the moon's argument of latitude `F`, longitude
/// of the ascending node `Omega`), deg, as cubic polynomials in JCE.
const NUTATION_ARGS: [[f64; 4]; 5] = [
    [297.85036, 445267.111480, -0.0019142, 1.0 / 189474.0],
    [357.52772, 35999.050340, -0.0001603, -1.0 / 300000.0],
    [134.96298, 477198.867398, 0.0086972, 1.0 / 56250.0],
    [93.27191, 483202.017538, -0.0036825, 1.0 / 327270.0],
    [125.04452, -1934.136261, 0.0020708, 1.0 / 450000.0],
];

/// `[SPA]` Table A4.3: multipliers `Y0..Y4` of `X0..X4`, and `[a, b, c, d]` with
/// `dpsi_i = (a + b JCE) sin(arg)`, `deps_i = (c + d JCE) cos(arg)`, in 0.0001 arcsec.
const NUTATION_TERMS: [([i8; 5], [f64; 4]); 63] = [
    ([0, 0, 0, 0, 1], [-171996.0, -174.2, 92025.0, 8.9]),
    ([-2, 0, 0, 2, 2], [-13187.0, -1.6, 5736.0, -3.1]),
    ([0, 0, 0, 2, 2], [-2274.0, -0.2, 977.0, -0.5]),
    ([0, 0, 0, 0, 2], [2062.0, 0.2, -895.0, 0.5]),
    ([0, 1, 0, 0, 0], [1426.0, -3.4, 54.0, -0.1]),
    ([0, 0, 1, 0, 0], [712.0, 0.1, -7.0, 0.0]),
    ([-2, 1, 0, 2, 2], [-517.0, 1.2, 224.0, -0.6]),
    ([0, 0, 0, 2, 1], [-386.0, -0.4, 200.0, 0.0]),
    ([0, 0, 1, 2, 2], [-301.0, 0.0, 129.0, -0.1]),
    ([-2, -1, 0, 2, 2], [217.0, -0.5, -95.0, 0.3]),
    ([-2, 0, 1, 0, 0], [-158.0, 0.0, 0.0, 0.0]),
    ([-2, 0, 0, 2, 1], [129.0, 0.1, -70.0, 0.0]),
    ([0, 0, -1, 2, 2], [123.0, 0.0, -53.0, 0.0]),
    ([2, 0, 0, 0, 0], [63.0, 0.0, 0.0, 0.0]),
    ([0, 0, 1, 0, 1], [63.0, 0.1, -33.0, 0.0]),
    ([2, 0, -1, 2, 2], [-59.0, 0.0, 26.0, 0.0]),
    ([0, 0, -1, 0, 1], [-58.0, -0.1, 32.0, 0.0]),
    ([0, 0, 1, 2, 1], [-51.0, 0.0, 27.0, 0.0]),
    ([-2, 0, 2, 0, 0], [48.0, 0.0, 0.0, 0.0]),
    ([0, 0, -2, 2, 1], [46.0, 0.0, -24.0, 0.0]),
    ([2, 0, 0, 2, 2], [-38.0, 0.0, 16.0, 0.0]),
    ([0, 0, 2, 2, 2], [-31.0, 0.0, 13.0, 0.0]),
    ([0, 0, 2, 0, 0], [29.0, 0.0, 0.0, 0.0]),
    ([-2, 0, 1, 2, 2], [29.0, 0.0, -12.0, 0.0]),
    ([0, 0, 0, 2, 0], [26.0, 0.0, 0.0, 0.0]),
    ([-2, 0, 0, 2, 0], [-22.0, 0.0, 0.0, 0.0]),
    ([0, 0, -1, 2, 1], [21.0, 0.0, -10.0, 0.0]),
    ([0, 2, 0, 0, 0], [17.0, -0.1, 0.0, 0.0]),
    ([2, 0, -1, 0, 1], [16.0, 0.0, -8.0, 0.0]),
    ([-2, 2, 0, 2, 2], [-16.0, 0.1, 7.0, 0.0]),
    ([0, 1, 0, 0, 1], [-15.0, 0.0, 9.0, 0.0]),
    ([-2, 0, 1, 0, 1], [-13.0, 0.0, 7.0, 0.0]),
    ([0, -1, 0, 0, 1], [-12.0, 0.0, 6.0, 0.0]),
    ([0, 0, 2, -2, 0], [11.0, 0.0, 0.0, 0.0]),
    ([2, 0, -1, 2, 1], [-10.0, 0.0, 5.0, 0.0]),
    ([2, 0, 1, 2, 2], [-8.0, 0.0, 3.0, 0.0]),
    ([0, 1, 0, 2, 2], [7.0, 0.0, -3.0, 0.0]),
    ([-2, 1, 1, 0, 0], [-7.0, 0.0, 0.0, 0.0]),
    ([0, -1, 0, 2, 2], [-7.0, 0.0, 3.0, 0.0]),
    ([2, 0, 0, 2, 1], [-7.0, 0.0, 3.0, 0.0]),
    ([2, 0, 1, 0, 0], [6.0, 0.0, 0.0, 0.0]),
    ([-2, 0, 2, 2, 2], [6.0, 0.0, -3.0, 0.0]),
    ([-2, 0, 1, 2, 1], [6.0, 0.0, -3.0, 0.0]),
    ([2, 0, -2, 0, 1], [-6.0, 0.0, 3.0, 0.0]),
    ([2, 0, 0, 0, 1], [-6.0, 0.0, 3.0, 0.0]),
    ([0, -1, 1, 0, 0], [5.0, 0.0, 0.0, 0.0]),
    ([-2, -1, 0, 2, 1], [-5.0, 0.0, 3.0, 0.0]),
    ([-2, 0, 0, 0, 1], [-5.0, 0.0, 3.0, 0.0]),
    ([0, 0, 2, 2, 1], [-5.0, 0.0, 3.0, 0.0]),
    ([-2, 0, 2, 0, 1], [4.0, 0.0, 0.0, 0.0]),
    ([-2, 1, 0, 2, 1], [4.0, 0.0, 0.0, 0.0]),
    ([0, 0, 1, -2, 0], [4.0, 0.0, 0.0, 0.0]),
    ([-1, 0, 1, 0, 0], [-4.0, 0.0, 0.0, 0.0]),
    ([-2, 1, 0, 0, 0], [-4.0, 0.0, 0.0, 0.0]),
    ([1, 0, 0, 0, 0], [-4.0, 0.0, 0.0, 0.0]),
    ([0, 0, 1, 2, 0], [3.0, 0.0, 0.0, 0.0]),
    ([0, 0, -2, 2, 2], [-3.0, 0.0, 0.0, 0.0]),
    ([-1, -1, 1, 0, 0], [-3.0, 0.0, 0.0, 0.0]),
    ([0, 1, 1, 0, 0], [-3.0, 0.0, 0.0, 0.0]),
    ([0, -1, 1, 2, 2], [-3.0, 0.0, 0.0, 0.0]),
    ([2, -1, -1, 2, 2], [-3.0, 0.0, 0.0, 0.0]),
    ([0, 0, 3, 2, 2], [-3.0, 0.0, 0.0, 0.0]),
    ([2, -1, 0, 2, 2], [-3.0, 0.0, 0.0, 0.0]),
];

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/sun_spa.csv");

    /// Angle difference `a - b`, deg, wrapped to (-180, 180].
    fn wrap_diff_deg(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(360.0);
        if d > 180.0 {
            d - 360.0
        } else {
            d
        }
    }

    /// Every row of the fixture `tests/data/sun_spa.csv` within 0.05 deg (elevation, azimuth) and 1 %
    /// (irradiance). The fixture's irradiance appears to use Spencer's (1971) Fourier series
    /// for `(R0/R)^2` (e.g. 1414.24 W/m^2 on 2026-01-13), which differs from
    /// `1367 / R^2` with the SPA `R` by up to about 0.1 %.
    #[test]
    fn matches_fixture_every_row() {
        let text = std::fs::read_to_string(FIXTURE)
            .unwrap_or_else(|e| panic!("cannot read fixture {FIXTURE}: {e}"));
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert_eq!(
            header.trim(),
            "lat_deg,lon_deg,utc,elevation_deg,azimuth_deg,extra_wm2"
        );
        let (mut worst_el, mut worst_az, mut worst_irr) = (0.0_f64, 0.0_f64, 0.0_f64);
        let (mut worst_el_row, mut worst_az_row, mut worst_irr_row) =
            (String::new(), String::new(), String::new());
        let mut rows = 0;
        let mut failures = Vec::new();
        for line in lines.filter(|l| !l.trim().is_empty()) {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            assert_eq!(f.len(), 6, "bad row: {line}");
            let lat: f64 = f[0].parse().unwrap();
            let lon: f64 = f[1].parse().unwrap();
            let t = parse_utc_iso8601(f[2]).unwrap_or_else(|| panic!("bad time in {line}"));
            let el_ref: f64 = f[3].parse().unwrap();
            let az_ref: f64 = f[4].parse().unwrap();
            let irr_ref: f64 = f[5].parse().unwrap();

            let p = sun_position(lat, lon, t).unwrap();
            let d_el = p.elevation_rad.to_degrees() - el_ref;
            let d_az = wrap_diff_deg(p.azimuth_rad.to_degrees(), az_ref);
            let d_irr = (p.extra_w_m2 - irr_ref) / irr_ref;
            if d_el.abs() > 0.05 || d_az.abs() > 0.05 || d_irr.abs() > 0.01 {
                failures.push(format!(
                    "{line}: d_el {d_el:+.4} deg, d_az {d_az:+.4} deg, d_irr {:+.3} %",
                    100.0 * d_irr
                ));
            }
            if d_el.abs() > worst_el.abs() {
                worst_el = d_el;
                worst_el_row = line.to_string();
            }
            if d_az.abs() > worst_az.abs() {
                worst_az = d_az;
                worst_az_row = line.to_string();
            }
            if d_irr.abs() > worst_irr.abs() {
                worst_irr = d_irr;
                worst_irr_row = line.to_string();
            }
            rows += 1;
        }
        println!("fixture {FIXTURE}: {rows} rows");
        println!("worst elevation error {worst_el:+.5} deg at {worst_el_row}");
        println!("worst azimuth error   {worst_az:+.5} deg at {worst_az_row}");
        println!(
            "worst irradiance error {:+.4} % at {worst_irr_row}",
            100.0 * worst_irr
        );
        assert!(rows > 0, "fixture has no rows");
        assert!(
            failures.is_empty(),
            "rows out of tolerance:\n{}",
            failures.join("\n")
        );
    }

    /// `[SPA]` Table A5.1 worked example (intermediate values as printed there): 2003-10-17 12:30:30 local (UTC-7), lat 39.742476,
    /// lon -105.1786, elevation 1830.14 m, dT = 67 s.
    #[test]
    fn matches_spa_worked_example() {
        let t = parse_utc_iso8601("2003-10-17T19:30:30Z").unwrap();
        let days_ut = (t - J2000_UNIX_S) / SECONDS_PER_DAY;
        assert!((days_ut + J2000_JD - 2_452_930.312_847).abs() < 1e-6);
        assert_eq!(J2000_UNIX_S, 946_728_000.0);
        let dt = 67.0;
        let jce = (days_ut + dt / SECONDS_PER_DAY) / DAYS_PER_JULIAN_CENTURY;
        let jme = jce / 10.0;

        let (l, b, r) = earth_heliocentric(jme);
        assert!((l - 24.018_261_691_7).abs() < 1e-7, "L {l}");
        assert!((b + 0.000_101_121_9).abs() < 1e-9, "B {b}");
        assert!((r - 0.996_542_297_4).abs() < 1e-9, "R {r}");

        let (dpsi, deps) = nutation(jce);
        assert!((dpsi + 0.003_998_40).abs() < 1e-8, "dpsi {dpsi}");
        assert!((deps - 0.001_666_57).abs() < 1e-8, "deps {deps}");
        let eps = true_obliquity_deg(jme, deps);
        assert!((eps - 23.440_465).abs() < 1e-6, "eps {eps}");

        let geo = geocentric_sun(days_ut, dt);
        assert!(
            (geo.alpha_deg - 202.227_41).abs() < 1e-5,
            "alpha {}",
            geo.alpha_deg
        );
        assert!(
            (geo.delta_deg + 9.314_34).abs() < 1e-5,
            "delta {}",
            geo.delta_deg
        );

        let topo = topocentric_sun(&geo, 39.742_476, -105.1786, 1830.14);
        assert!(
            (topo.hour_angle_deg - 11.106_27).abs() < 1e-5,
            "H' {}",
            topo.hour_angle_deg
        );
        assert!(
            (topo.delta_deg + 9.316_179).abs() < 1e-6,
            "delta' {}",
            topo.delta_deg
        );
        assert!(
            (topo.elevation_deg - 39.872_046).abs() < 1e-5,
            "e0 {}",
            topo.elevation_deg
        );
        let az = topo.azimuth_deg.rem_euclid(360.0);
        assert!((az - 194.340_241).abs() < 1e-5, "azimuth {az}");
    }

    #[test]
    fn rejects_bad_inputs() {
        let t = 1.77e9;
        assert!(sun_position(f64::NAN, 0.0, t).is_none());
        assert!(sun_position(0.0, f64::NAN, t).is_none());
        assert!(sun_position(0.0, 0.0, f64::NAN).is_none());
        assert!(sun_position(f64::INFINITY, 0.0, t).is_none());
        assert!(sun_position(0.0, f64::NEG_INFINITY, t).is_none());
        assert!(sun_position(0.0, 0.0, f64::INFINITY).is_none());
        assert!(sun_position(90.000_001, 0.0, t).is_none());
        assert!(sun_position(-90.5, 0.0, t).is_none());
        assert!(sun_position(90.0, 0.0, t).is_some());
        assert!(sun_position(-90.0, 0.0, t).is_some());
        assert!(sun_position(45.0, 540.0, t).is_some());
    }

    #[test]
    fn dir_enu_is_unit_and_consistent() {
        let t0 = parse_utc_iso8601("2026-03-20T00:00:00Z").unwrap();
        let mut n = 0;
        for lat in [-90.0, -66.5, -33.3, 0.0, 12.7, 45.0, 78.9, 90.0] {
            for lon in [-180.0, -97.3, 0.0, 23.4, 151.2, 180.0] {
                for k in 0..24 {
                    let t = t0 + f64::from(k) * 15.3 * 86_400.0 + f64::from(k) * 3_700.0;
                    let p = sun_position(lat, lon, t).unwrap();
                    let [e, nn, u] = p.dir_enu;
                    assert!(((e * e + nn * nn + u * u).sqrt() - 1.0).abs() < 1e-12);
                    let (el, az) = (p.elevation_rad, p.azimuth_rad);
                    assert!((e - el.cos() * az.sin()).abs() < 1e-12);
                    assert!((nn - el.cos() * az.cos()).abs() < 1e-12);
                    assert!((u - el.sin()).abs() < 1e-12);
                    assert!((0.0..std::f64::consts::TAU).contains(&az), "az {az}");
                    assert!(el.abs() <= std::f64::consts::FRAC_PI_2);
                    assert!((0.98..1.02).contains(&p.distance_au));
                    let irr = SOLAR_CONSTANT_W_M2 / (p.distance_au * p.distance_au);
                    assert!((p.extra_w_m2 - irr).abs() < 1e-9);
                    n += 1;
                }
            }
        }
        assert_eq!(n, 8 * 6 * 24);
    }

    #[test]
    fn perihelion_and_aphelion_distance() {
        // Perihelion 2026-01-03 ~0.98333 AU, aphelion 2026-07-06 ~1.01665 AU.
        let peri =
            sun_position(0.0, 0.0, parse_utc_iso8601("2026-01-03T17:00:00Z").unwrap()).unwrap();
        let aph =
            sun_position(0.0, 0.0, parse_utc_iso8601("2026-07-06T17:00:00Z").unwrap()).unwrap();
        assert!(
            (peri.distance_au - 0.98333).abs() < 2e-4,
            "{}",
            peri.distance_au
        );
        assert!(
            (aph.distance_au - 1.01665).abs() < 2e-4,
            "{}",
            aph.distance_au
        );
    }

    #[test]
    fn parses_iso8601() {
        assert_eq!(parse_utc_iso8601("1970-01-01T00:00:00Z"), Some(0.0));
        assert_eq!(
            parse_utc_iso8601("2000-01-01T12:00:00Z"),
            Some(946_728_000.0)
        );
        assert_eq!(
            parse_utc_iso8601("2024-02-29T00:00:00Z"),
            Some(1_709_164_800.0)
        );
        assert_eq!(
            parse_utc_iso8601("2026-01-13T17:18:30Z"),
            Some(1_768_324_710.0)
        );
        assert_eq!(parse_utc_iso8601("1969-12-31T23:59:59Z"), Some(-1.0));
        assert_eq!(
            parse_utc_iso8601("2026-01-13t17:18:30z"),
            Some(1_768_324_710.0)
        );
        let frac = parse_utc_iso8601("2026-01-13T17:18:30.250Z").unwrap();
        assert!((frac - 1_768_324_710.25).abs() < 1e-6);
        let frac1 = parse_utc_iso8601("2026-01-13T17:18:30.5Z").unwrap();
        assert!((frac1 - 1_768_324_710.5).abs() < 1e-6);
        // Leap second maps onto the next minute's second 0.
        assert_eq!(
            parse_utc_iso8601("2016-12-31T23:59:60Z"),
            parse_utc_iso8601("2017-01-01T00:00:00Z")
        );

        for bad in [
            "",
            "garbage",
            "2026-01-13T17:18:30",
            "2026-01-13 17:18:30Z",
            "2026-01-13T17:18:30.Z",
            "2026-01-13T17:18:30.12a4Z",
            "2026-01-13T17:18:30+00:00",
            "2026-01-13T17:18:30ZZ",
            "2026-13-01T00:00:00Z",
            "2026-00-01T00:00:00Z",
            "2026-01-00T00:00:00Z",
            "2023-02-29T00:00:00Z",
            "2100-02-29T00:00:00Z",
            "2026-04-31T00:00:00Z",
            "2026-01-13T24:00:00Z",
            "2026-01-13T23:60:00Z",
            "2026-01-13T23:59:61Z",
            "26-01-13T17:18:30Z",
            "2026-1-13T17:18:30Z",
            "2026/01/13T17:18:30Z",
            "2026-01-13T17:18:3\u{e9}Z",
            "\u{e9}\u{e9}\u{e9}\u{e9}-01-13T17:18:30Z",
            "+026-01-13T17:18:30Z",
        ] {
            assert_eq!(parse_utc_iso8601(bad), None, "accepted {bad:?}");
        }
    }

    #[test]
    fn delta_t_plausible() {
        assert!((delta_t_s(2000.0) - 63.86).abs() < 0.01);
        for y in [2020.0, 2025.0, 2026.5] {
            let dt = delta_t_s(y);
            assert!((69.0..78.0).contains(&dt), "{y}: {dt}");
        }
        // Observed values [EM] Table: 1900 -2.7 s, 1950 29.1 s, 1990 56.9 s.
        assert!((delta_t_s(1900.0) + 2.79).abs() < 0.1);
        assert!((delta_t_s(1950.0) - 29.07).abs() < 0.1);
        assert!((delta_t_s(1990.0) - 56.9).abs() < 0.5);
        // Segments join continuously (within a second) at their boundaries.
        for y in [
            -500.0, 500.0, 1600.0, 1700.0, 1800.0, 1860.0, 1900.0, 1920.0, 1941.0, 1961.0, 1986.0,
            2005.0, 2050.0, 2150.0,
        ] {
            let jump = delta_t_s(y + 1e-9) - delta_t_s(y - 1e-9);
            assert!(jump.abs() < 1.0, "jump {jump} at {y}");
        }
        assert!(delta_t_s(f64::NAN).is_nan());
    }
}
