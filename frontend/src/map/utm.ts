// WGS84 <-> UTM (transverse Mercator, Krüger series to n^3: about a millimetre within a zone).
// Used by the metric grid so its lines are real eastings and northings.

const A_EARTH = 6378137.0;
const F = 1 / 298.257223563;
const N = F / (2 - F);
const K0 = 0.9996;
const E0 = 500_000;
const N0_SOUTH = 10_000_000;

const A = (A_EARTH / (1 + N)) * (1 + (N * N) / 4 + (N ** 4) / 64);
const ALPHA = [N / 2 - (2 / 3) * N ** 2 + (5 / 16) * N ** 3, (13 / 48) * N ** 2 - (3 / 5) * N ** 3, (61 / 240) * N ** 3];
const BETA = [N / 2 - (2 / 3) * N ** 2 + (37 / 96) * N ** 3, (1 / 48) * N ** 2 + (1 / 15) * N ** 3, (17 / 480) * N ** 3];
const DELTA = [2 * N - (2 / 3) * N ** 2 - 2 * N ** 3, (7 / 3) * N ** 2 - (8 / 5) * N ** 3, (56 / 15) * N ** 3];
const TWO_SQRT_N = (2 * Math.sqrt(N)) / (1 + N);
const RAD = Math.PI / 180;

export interface UtmZone {
  zone: number; // 1..60
  south: boolean;
}

export function zoneOf(lon: number, lat: number): UtmZone {
  const zone = Math.min(60, Math.max(1, Math.floor((lon + 180) / 6) + 1));
  return { zone, south: lat < 0 };
}

function centralMeridian(zone: number): number {
  return (zone * 6 - 183) * RAD;
}

/** lon/lat in degrees -> [easting, northing] in metres in the given zone. */
export function toUtm(lon: number, lat: number, z: UtmZone): [number, number] {
  const phi = lat * RAD;
  const dl = lon * RAD - centralMeridian(z.zone);
  const sinPhi = Math.sin(phi);
  const t = Math.sinh(Math.atanh(sinPhi) - TWO_SQRT_N * Math.atanh(TWO_SQRT_N * sinPhi));
  const xi = Math.atan2(t, Math.cos(dl));
  const eta = Math.atanh(Math.sin(dl) / Math.sqrt(1 + t * t));
  let e = eta;
  let n = xi;
  for (let j = 1; j <= 3; j++) {
    const a = ALPHA[j - 1]!;
    e += a * Math.cos(2 * j * xi) * Math.sinh(2 * j * eta);
    n += a * Math.sin(2 * j * xi) * Math.cosh(2 * j * eta);
  }
  return [E0 + K0 * A * e, (z.south ? N0_SOUTH : 0) + K0 * A * n];
}

/** [easting, northing] in metres in the given zone -> [lon, lat] in degrees. */
export function fromUtm(easting: number, northing: number, z: UtmZone): [number, number] {
  const xi = (northing - (z.south ? N0_SOUTH : 0)) / (K0 * A);
  const eta = (easting - E0) / (K0 * A);
  let xiP = xi;
  let etaP = eta;
  for (let j = 1; j <= 3; j++) {
    const b = BETA[j - 1]!;
    xiP -= b * Math.sin(2 * j * xi) * Math.cosh(2 * j * eta);
    etaP -= b * Math.cos(2 * j * xi) * Math.sinh(2 * j * eta);
  }
  const chi = Math.asin(Math.sin(xiP) / Math.cosh(etaP));
  let phi = chi;
  for (let j = 1; j <= 3; j++) phi += DELTA[j - 1]! * Math.sin(2 * j * chi);
  const lon = centralMeridian(z.zone) + Math.atan2(Math.sinh(etaP), Math.cos(xiP));
  return [lon / RAD, phi / RAD];
}
