"""Music and text conditioning: audio loading, the model's log-Mel, beats for display/metrics, text encoders.

Nothing heavy is imported here: text encoders import torch (transformers only for a model folder without a
tokenizer.json) when constructed, log_mel needs numpy alone, and librosa is imported by the beat tracker.
"""
from .audio import (
                    AMIN,
                    AUDIO_FPS,
                    DEFAULT_MAX_SECONDS,
                    FMAX,
                    FMIN,
                    HARD_MAX_SECONDS,
                    HOP,
                    N_FFT,
                    N_MELS,
                    SILENCE_DB,
                    SR,
                    AudioClip,
                    AudioError,
                    load_audio,
                    log_mel,
                    mel_frames_for,
                    mel_window,
                    waveform_peaks,
)
from .beats import beat_times, onset_envelope, tempo_map_beats
from .text import ClipTextEncoder, TextEncoder, TextEncoderError, make_text_encoder

__all__ = [
    "AMIN", "AUDIO_FPS", "DEFAULT_MAX_SECONDS", "FMAX", "FMIN", "HARD_MAX_SECONDS", "HOP", "N_FFT", "N_MELS",
    "SILENCE_DB", "SR", "AudioClip", "AudioError", "load_audio", "log_mel", "mel_frames_for", "mel_window",
    "waveform_peaks", "beat_times", "onset_envelope", "tempo_map_beats", "ClipTextEncoder", "TextEncoder",
    "TextEncoderError", "make_text_encoder",
]
