"""rosbag2 bags: a writer of MCAP bags, and a reader of MCAP and sqlite3 (.db3) bags that keeps
what a damaged or unfinished bag still holds.

Modules
-------
schema
    Message definitions (:func:`schema_text`), RIHS01 type hashes (:func:`type_hash`) and QoS
    profiles (:func:`qos_yaml`) as rosbag2 writes them; where definitions are looked up
    (:func:`share_dirs`).
writer
    :class:`BagWriter`: chunked, size-rotated ``.mcap`` files, finished on exit, and their
    ``metadata.yaml`` (version 9, as rosbag2 Jazzy writes it).
reader
    :class:`BagMessage`, :class:`BagContents`, :func:`read_bag` and :func:`recover_bag`: every
    file of a bag into one ``BagContents`` (MCAP, sqlite3, zstd-compressed files or messages).
listing
    A bag path's members (:func:`bag_files`): the files ``metadata.yaml`` lists, then the other
    ``*.mcap`` and ``*.db3`` files, never one outside the bag directory.
mcap_scan
    One MCAP file's bytes, read through its chunk index or record by record, resynchronising at
    the next readable chunk after a damaged part.
db3
    rosbag2's sqlite3 storage files, read read-only and with damage care.
files
    Opening a bag's files: regular files only, never blocking on a FIFO or a device.

This package needs the ROS message packages only for schema text (files under share/) and for
(de)serialisation in the reader helpers; it never starts rclpy.
"""
from .listing import bag_files
from .reader import BagContents, BagMessage, read_bag, recover_bag
from .schema import qos_yaml, schema_text, share_dirs, type_hash
from .writer import BagWriter

__all__ = ['BagWriter', 'BagMessage', 'BagContents', 'read_bag', 'recover_bag', 'bag_files',
           'schema_text', 'type_hash', 'share_dirs', 'qos_yaml']
