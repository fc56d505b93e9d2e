<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<K1 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>536.2 0. 342.5 0. 536.2 235.1 0. 0. 1.</data></K1>
<D1 type_id="opencv-matrix">
  <rows>1</rows>
  <cols>5</cols>
  <dt>d</dt>
  <data>-0.26 -0.046 0.0013 -0.00027 0.25</data></D1>
<K2 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>536.2 0. 326.4 0. 536.2 249.4 0. 0. 1.</data></K2>
<D2 type_id="opencv-matrix">
  <rows>1</rows>
  <cols>5</cols>
  <dt>d</dt>
  <data>-0.28 0.093 -0.0006 0.00048 -0.031</data></D2>
<R type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>1. 0.0047 -0.0040 -0.0047 1. 0.0039 0.0040 -0.0039 1.</data></R>
<T type_id="opencv-matrix">
  <rows>3</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>-3.33 0.038 -0.0014</data></T>
<rms>0.405</rms>
<pairs_used>13</pairs_used>
</opencv_storage>
