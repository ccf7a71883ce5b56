"""How a bag's MCAP file is written: rosbag2's storage preset profiles (no heavy imports:
the node's parameter table and the commands' options take their names from here)."""

from dataclasses import dataclass

CHUNK_SIZE = 1 << 20         # bytes, mcap C++'s DefaultChunkSize; chunks also close on every flush()
ZSTD_DEFAULT_LEVEL = 1       # compression='zstd' without a zstd preset: mcap C++'s Default


@dataclass(frozen=True)
class StoragePreset:
    """How the MCAP file's chunks are written: compression ('none' or 'zstd'), the zstd level,
    the chunk size (bytes) and whether each chunk records the CRC of its records."""

    compression: str
    zstd_level: int
    chunk_size: int
    chunk_crc: bool


# rosbag2's MCAP storage presets (`ros2 bag record --storage-preset-profile`; Jazzy's
# rosbag2_storage_mcap/src/mcap_storage.cpp): the plugin's defaults are no chunk
# compression and no chunk CRC (noChunkCRC), then the preset's options; the zstd levels are
# mcap C++'s ZStdCompressionLevel (Fastest -5, Default 1, Slowest 19); its chunk size 1 MiB
# (zstd_small 4 MiB). Not offered: 'fastwrite' (an unchunked file). The summary's CRC is
# written in every preset, as there.
STORAGE_PRESETS = {
    'none': StoragePreset('none', ZSTD_DEFAULT_LEVEL, CHUNK_SIZE, False),   # the level: compression='zstd'
    'zstd_fast': StoragePreset('zstd', -5, CHUNK_SIZE, False),
    'zstd_small': StoragePreset('zstd', 19, 4 << 20, False),
}
DEFAULT_STORAGE_PRESET = 'none'


def preset_named(name):
    """STORAGE_PRESETS[name]; ValueError naming the presets for another name."""
    try:
        return STORAGE_PRESETS[name]
    except (KeyError, TypeError):
        raise ValueError(f'storage preset profile {name!r}: expected one of '
                         f'{", ".join(STORAGE_PRESETS)}') from None
