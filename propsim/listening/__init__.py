"""Listening to real audio: a drone's shaft speeds from its sound (from the audio or an rpm
log), which shaft orders a recording holds, a digital twin fitted to a recording, and faults
injected into real recordings through that twin."""
