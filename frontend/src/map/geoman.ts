// Loads leaflet-geoman after the global L exists (import order is evaluation order).

import "./leaflet";
import "@geoman-io/leaflet-geoman-free";
import "@geoman-io/leaflet-geoman-free/dist/leaflet-geoman.css";
