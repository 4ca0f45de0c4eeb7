"""Enrolment: a drone's own healthy recordings become that drone's own detector, judged
against its own sound (``diag enroll``)."""
