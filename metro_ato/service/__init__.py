"""A line service: one train serving every station of a journey, up and back, by timetable.

`schedule` lays the journeys of a service end to end (round trips, layovers); `planner` plans
them and re-plans from a train state (`journey.replan`); `line_trip` is the plant's side
(stations, dwell, timetabled departures, events, dwell extensions); `closed_loop` runs a
service in the core, as the node graph runs it; `kpis` judges a run against its timetable."""
